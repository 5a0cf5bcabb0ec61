"""The trained model as one self-describing artefact: a run's checkpoint (checkpoint.py: format, reading, the
weights-only load, `load_model`), a shipped model file (shipped_file.py) and the catalogue of the shipped models
(index.py, amdcli/zoo/models/index.json). Every stage that uses a trained model imports this package, never
train/ or the release tooling in zoo/."""
