"""softraster's version, in one place: ``softraster.__version__`` and every file that records
which softraster wrote it (golden manifests, comparison reports) read it from here."""

__version__ = "0.1.0"
