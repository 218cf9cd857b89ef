"""Human teacher: a person ranks the frames at a local web page.

* :mod:`~rankrl.teachers.human.answers`: what a submission may hold, and its checks;
* :mod:`~rankrl.teachers.human.session`: the batch of open queries between page and teacher;
* :mod:`~rankrl.teachers.human.server`: the token-guarded local HTTP server (standard library);
* :mod:`~rankrl.teachers.human.teacher`: :class:`HumanTeacher`, the Teacher that waits for the person;
* ``page/``: the page itself (HTML, CSS, JavaScript; no build step, no network).
"""

from rankrl.teachers.human.teacher import HumanTeacher

__all__ = ["HumanTeacher"]
