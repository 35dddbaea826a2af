"""Analyses of trained runs: each module exposes run(run_dir, data_root, split, *, out_dir, ...) -> dict."""
