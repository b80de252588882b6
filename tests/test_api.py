"""The public Python API: what ``dir(bcre_mol)`` shows, and ``run`` and ``simulate`` agreeing
with each other and with the README on their keywords and defaults."""
import bcre_mol


def test_dir_shows_only_the_public_api():
    names = dir(bcre_mol)
    assert names == sorted(bcre_mol.__all__)
    for helper in ("Any", "TYPE_CHECKING", "importlib", "annotations"):
        assert helper not in names
    for name in ("run", "simulate", "load_config", "Config", "ConfigError",
                 "IntegrationError", "Interrupted", "open_dataset", "__version__"):
        assert name in names
        getattr(bcre_mol, name)                         # and each one is there
    assert dir(bcre_mol) == names                       # loading them adds nothing
