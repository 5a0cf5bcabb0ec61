"""The working-folder convention: where each stage looks for its inputs when no path is typed.

    data/<dataset>/      `amd preprocess nuscenes|eth-ucy` output (manifest.json + parts): data/nuscenes, data/eth-ucy
    runs/<name>/         `amd train` run folders: runs/<dataset>[-<split>]-<ablation>, then -2, -3, ... (run.json marks
                         a finished run and names its data set)
    preds/               `amd predict` on a part: preds/<part>-<model>.parquet (a raw scene file gets
                         <scene>.predictions.parquet beside it)

Raw data roots come from an argument, else an environment variable, else the usual places (raw_roots.py).
"""
