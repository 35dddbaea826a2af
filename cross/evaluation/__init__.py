"""Evaluation of trained runs (SPEC section 5): predictions, metrics, `cross eval`.

- `metrics`  localization / orientation metrics from arrays or a predictions file
- `predict`  run the search on a split for one setting, one record per sample
- `runner`   `evaluate_run`: every configured setting -> predictions-SPLIT.jsonl and
             metrics-SPLIT.json in the run folder
"""
