"""Shipped models: trained AMD weights inside the package (amdcli/zoo/models, listed by its index.json).

    from amdcli.zoo import for_data, get, list_models
    get("nuscenes").path                   # the weights file, loadable by `amd predict --checkpoint`
    for_data("eth-ucy", "zara1")           # the leave-one-out model that held zara1 out

The catalogue and the file format live in amdcli/artifact/ (index.py, shipped_file.py); this package holds the
files and the release tooling that packs a finished run (pack.py) and checks a shipped file (check.py).
"""

from amdcli.artifact.index import ZooModel, for_data, get, list_models, resolve_checkpoint, zoo_dir

__all__ = ["ZooModel", "for_data", "get", "list_models", "resolve_checkpoint", "zoo_dir"]
