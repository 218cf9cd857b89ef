"""rankrl: robot reward learning from vision-language-model rankings."""

__version__ = "0.1.0"
