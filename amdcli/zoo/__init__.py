"""Shipped models: trained AMD weights inside the package, listed by amdcli/zoo/models/index.json.

    from amdcli.zoo import for_data, get, list_models
    get("nuscenes").path                   # the weights file, loadable by `amd predict --checkpoint`
    for_data("eth-ucy", "zara1")           # the leave-one-out model that held zara1 out

The file format is in shipped_file.py, the index in index.py, packing a finished run in pack.py.
"""

from amdcli.zoo.index import ZooModel, for_data, get, list_models, resolve_checkpoint, zoo_dir

__all__ = ["ZooModel", "for_data", "get", "list_models", "resolve_checkpoint", "zoo_dir"]
