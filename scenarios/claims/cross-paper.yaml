# The CROSS paper's claims that the testbed can test (cross/experiments/claims.py): each compares two rows
# of one of the paper's tables, measured on the testbed with the same two configurations.
# `cross summarize EXP_DIR ... --claims scenarios/claims/cross-paper.yaml --out docs/claims.md` fills in the
# testbed's figures and verdicts from the finished experiment folders (issue 12).
claims:
  # tab:ablation (VIGOR same-area; the paper's unknown-orientation protocol: exhaustive search)
  - id: ablation-3dga
    words: "Introducing 3D-grounded alignment reduces the mean localization error from 10.70 m to 8.20 m"
    table: tab:ablation
    measure: {experiment: ablation, dataset: vigor-like, setting: ori180_t20_exhaustive, metric: loc_mean_m}
    before: {label: baseline, name: baseline, paper: 10.70}
    after: {label: 3dga, name: +3DGA, paper: 8.20}
    why: "CROSS with its node depth swapped for the exact depth (oracle, no retraining) has a median of {explain}; its own is the oracle's 'none' row (docs/results.md)"
    explain: {experiment: oracle, dataset: vigor-like, analysis: oracle, row: depth, metric: loc_median_m, label: default}
  - id: ablation-sam
    words: "Adding structure-aware matching further improves the mean localization error to 4.09 m"
    table: tab:ablation
    measure: {experiment: ablation, dataset: vigor-like, setting: ori180_t20_exhaustive, metric: loc_mean_m}
    before: {label: 3dga, name: +3DGA, paper: 8.20}
    after: {label: 3dga+sam, name: +SAM, paper: 4.09}
    why: "CROSS with its embeddings swapped for one-hot exact classes (oracle, no retraining) has a median of {explain}; its own is the oracle's 'none' row (docs/results.md)"
    explain: {experiment: oracle, dataset: vigor-like, analysis: oracle, row: semantics, metric: loc_median_m, label: default}
  - id: ablation-hr
    words: "[Hypothesis ranking] further reduces the mean localization error to 2.34 m"
    table: tab:ablation
    measure: {experiment: ablation, dataset: vigor-like, setting: ori180_t20_exhaustive, metric: loc_mean_m}
    before: {label: 3dga+sam, name: +SAM, paper: 4.09}
    after: {label: cross, name: CROSS, paper: 2.34}
    why: "ranking against hypotheses near the truth trains the score's basin the search needs"
  - id: ablation-hr-orientation
    words: "... and the mean orientation error to 4.28°"
    table: tab:ablation
    unit: "°"
    measure: {experiment: ablation, dataset: vigor-like, setting: ori180_t20_exhaustive, metric: ori_mean_deg}
    before: {label: 3dga+sam, name: +SAM, paper: 14.30}
    after: {label: cross, name: CROSS, paper: 4.28}
    why: "regression averages the 180° flips of symmetric streets; ranking picks one"
  - id: ablation-median
    words: "the full CROSS model ... achieving the best performance across all metrics (median 9.92 → 1.24 m)"
    table: tab:ablation
    measure: {experiment: ablation, dataset: vigor-like, setting: ori180_t20_exhaustive, metric: loc_median_m}
    before: {label: baseline, name: baseline, paper: 9.92}
    after: {label: cross, name: CROSS, paper: 1.24}
    why: "the three modules together against direct 2D matching with pose regression"
  # tab:vigor-weak (VIGOR, +-45 deg): what dropping the orientation label costs
  - id: weak-3dof-same-area
    words: "Even under this substantially weaker supervision [3-DoF weak], CROSS remains robust (same-area mean 3.09 m → 4.29 m at ±45°)"
    table: tab:vigor-weak
    measure: {experiment: recipe-weak, dataset: vigor-like, split: test_same, setting: ori45_t20_c2f, metric: loc_mean_m}
    before: {label: supervision=weak_2dof, name: 2-DoF weak, paper: 3.09}
    after: {label: supervision=weak_3dof, name: 3-DoF weak, paper: 4.29}
    why: "the 3-DoF ranking compares whole pairs only; without the yaw label nothing ties the score to where the ground image lies in its tile (docs/recipe.md)"
  - id: weak-3dof-cross-area
    words: "... and across areas (cross-area mean 2.98 m → 3.88 m at ±45°)"
    table: tab:vigor-weak
    measure: {experiment: recipe-weak, dataset: vigor-like, split: test_cross, setting: ori45_t20_c2f, metric: loc_mean_m}
    before: {label: supervision=weak_2dof, name: 2-DoF weak, paper: 2.98}
    after: {label: supervision=weak_3dof, name: 3-DoF weak, paper: 3.88}
    why: "as on the same-area split"
  # tab:ablation-semantic (VIGOR)
  - id: semantics-wo-sam
    words: "the cross-view semantic retrieval R@1 dropping from around 80 to below 50 [without SAM]"
    table: tab:ablation-semantic
    unit: "%"
    better: higher
    measure: {experiment: semantics, dataset: vigor-like, analysis: semantics, row: trained, metric: r1_g2s}
    before: {label: full, name: CROSS, paper: 76.89}
    after: {label: wo-sam, name: w/o SAM, paper: 41.96}
    why: "point-wise matching penalises same-class matches at other places (the semantics analysis, docs/results.md)"
  # tab:ablation-structure (KITTI)
  - id: structure-wo-3dga
    words: "Without explicit 3D grounding, ... the AbsRel error increasing from 0.183 to 0.792"
    table: tab:ablation-structure
    unit: ""
    measure: {experiment: structure, dataset: kitti-like, analysis: depth, row: model, metric: abs_rel}
    before: {label: full, name: CROSS, paper: 0.183}
    after: {label: wo-3dga, name: w/o 3DGA, paper: 0.792}
    why: "2D-2D matching never reads depth, so only the monocular term shapes it"
  - id: structure-wo-mono
    words: "removing only the monocular-guided loss mildly degrades the structure prediction accuracy"
    table: tab:ablation-structure
    unit: ""
    measure: {experiment: structure, dataset: kitti-like, analysis: depth, row: model, metric: abs_rel}
    before: {label: full, name: CROSS, paper: 0.183}
    after: {label: wo-mono, name: w/o mono, paper: 0.315}
    why: "the ranking alone sets depth where nodes are scored; the prior fills the rest"
  # tab:kitti-depth (KITTI, 2-DoF weak): the trained depth against the monocular prior
  - id: structure-weak-beats-prior
    words: "CROSS ... learns metric depth better than its monocular prior (AbsRel 0.285 → 0.235)"
    table: tab:kitti-depth
    unit: ""
    measure: {experiment: structure, dataset: kitti-like, analysis: depth, metric: abs_rel}
    before: {label: weak_2dof, row: mono_prior, name: mono prior, paper: 0.285}
    after: {label: weak_2dof, row: model, name: CROSS 2-DoF weak, paper: 0.235}
    why: "the simulated prior's per-image scale error is what the ranking corrects"
  # tab:ablation-geometry (KITTI, zero-shot ground-to-ground)
  - id: geometry-wo-hr
    words: "its zero-shot ground-to-ground localization error increasing from 1.01 m to 4.09 m [without hypothesis ranking]"
    table: tab:ablation-geometry
    measure: {experiment: geometry, dataset: kitti-like, analysis: geometry, row: ground_to_ground, metric: loc_mean_m}
    before: {label: cross, name: CROSS, paper: 1.01}
    after: {label: wo-hr, name: w/o HR, paper: 4.09}
    why: "a regressed pose is tied to the ground-to-satellite transformation seen in training"
  # tab:noise (VIGOR same-area)
  - id: robustness-noise
    words: "The mean localization error increases only mildly from 1.91 m to 2.92 m [from ±10 to ±40 m]"
    table: tab:noise
    measure: {experiment: robustness, dataset: vigor-like, metric: loc_mean_m}
    before: {label: default, setting: ori180_t10_exhaustive, name: "±10 m", paper: 1.91}
    after: {label: default, setting: ori180_t40_exhaustive, name: "±40 m", paper: 2.92}
    why: "a wider initial box holds more look-alike places for the search to confuse"
