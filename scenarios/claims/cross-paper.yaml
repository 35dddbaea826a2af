# The CROSS paper's claims that the testbed can test (cross/experiments/claims.py): each compares two rows
# of one of the paper's tables, measured on the testbed with the same two configurations.
# `cross summarize EXP_DIR ... --claims scenarios/claims/cross-paper.yaml --out docs/claims.md` fills in the
# testbed's figures and verdicts from the finished experiment folders (issue 12).
# `kind: bound` marks a claim that a cost is small ("only mildly", "remains robust"): judged on
# the testbed's relative cost against twice the paper's (at least 10 %), not on its direction.
claims:
  # tab:kitti-full (KITTI, CROSS-DINOv2 rows; the testbed's backbone is its CPU CNN)
  - id: kitti-full-area-gap
    kind: bound
    words: "the smaller gap achieved by CROSS [between the same-area and cross-area settings] suggests that it learns a more transferable localization mechanism"
    table: tab:kitti-full
    measure: {experiment: recipe-kitti, dataset: kitti-like, setting: ori10_t20_c2f, metric: loc_mean_m}
    before: {label: default, split: test_same, name: "same-area ±10°", paper: 2.86}
    after: {label: default, split: test_cross, name: "cross-area ±10°", paper: 3.24}
    why: "kitti-like's cross-area town is a village, a style its training towns do not have, where KITTI's cross-area split is other roads of the same city; the 320 × 96 front image of 2026-12-25 fits the training styles better without transferring to the unseen style (docs/recipe.md, 'The front image at 320 × 96')"
  - id: kitti-full-orientation
    kind: bound
    words: "CROSS is more robust to severe orientation ambiguity (cross-area mean 3.24 m at ±10° → 3.50 m at ±180°)"
    table: tab:kitti-full
    measure: {experiment: recipe-kitti, dataset: kitti-like, split: test_cross, metric: loc_mean_m}
    before: {label: default, setting: ori10_t20_c2f, name: "±10°", paper: 3.24}
    after: {label: default, setting: ori180_t20_c2f, name: "±180°", paper: 3.50}
    why: "the median at ±180° is {explain} (±10°: docs/results.md, recipe-kitti), so most samples pay for the wider yaw search, not only those that take the reverse heading of a straight road"
    explain: {experiment: recipe-kitti, dataset: kitti-like, split: test_cross, setting: ori180_t20_c2f, metric: loc_median_m, label: default}
  # tab:vigor-full (VIGOR, CROSS-DINOv2 rows)
  - id: vigor-full-orientation-cross-area
    kind: bound
    words: "When orientation is known, CROSS remains superior, obtaining a mean/median localization error of 2.00/1.19 m [against 2.25/1.22 m unknown, cross-area]"
    table: tab:vigor-full
    measure: {experiment: recipe-full, dataset: vigor-like, split: test_cross, metric: loc_mean_m}
    before: {label: default, setting: ori0_t20_c2f, name: known, paper: 2.00}
    after: {label: default, setting: ori180_t20_c2f, name: unknown, paper: 2.25}
    why: "the median at ±180° is {explain}: the mean's cost comes from a minority of samples, the 180° flips of symmetric streets (an exact class score is ambiguous on 5-25 % of samples, docs/recipe.md)"
    explain: {experiment: recipe-full, dataset: vigor-like, split: test_cross, setting: ori180_t20_c2f, metric: loc_median_m, label: default}
  - id: vigor-full-orientation-same-area
    kind: bound
    words: "Similar trends are observed in the same-area setting (known 2.13 m → unknown 2.34 m mean)"
    table: tab:vigor-full
    measure: {experiment: recipe-full, dataset: vigor-like, split: test_same, metric: loc_mean_m}
    before: {label: default, setting: ori0_t20_c2f, name: known, paper: 2.13}
    after: {label: default, setting: ori180_t20_c2f, name: unknown, paper: 2.34}
    why: "the median at ±180° is {explain}; as on the cross-area split"
    explain: {experiment: recipe-full, dataset: vigor-like, split: test_same, setting: ori180_t20_c2f, metric: loc_median_m, label: default}
  - id: vigor-full-area-gap
    kind: bound
    words: "reliable generalization across different geographic regions (unknown orientation: same-area mean 2.34 m, cross-area 2.25 m)"
    table: tab:vigor-full
    measure: {experiment: recipe-full, dataset: vigor-like, setting: ori180_t20_c2f, metric: loc_mean_m}
    before: {label: default, split: test_same, name: same-area, paper: 2.34}
    after: {label: default, split: test_cross, name: cross-area, paper: 2.25}
    why: "vigor-like's cross-area towns are other towns of the training styles, as VIGOR's cross-area cities are other cities of the same kind"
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
    kind: bound
    words: "Even under this substantially weaker supervision [3-DoF weak], CROSS remains robust (same-area mean 3.09 m → 4.29 m at ±45°)"
    table: tab:vigor-weak
    measure: {experiment: recipe-weak, dataset: vigor-like, split: test_same, setting: ori45_t20_c2f, metric: loc_mean_m}
    before: {label: supervision=weak_2dof, name: 2-DoF weak, paper: 3.09}
    after: {label: supervision=weak_3dof, name: 3-DoF weak, paper: 4.29}
    why: "the testbed's 3-DoF models do not localize at all (worse than always answering the tile centre, ~13.9 m): ranking whole pairs is learned as a bag of features that tells tiles apart without placing the ground image in its tile (the score is flat around the truth), and every probe of docs/recipe.md (sure negatives, mirrored tiles, one-town batches, a marginal pool, batch 8) left it at chance, so this fails on the testbed's CPU recipe, not necessarily in the method (the paper's frozen DINOv2 at 1024 px is not reproduced)"
  - id: weak-3dof-cross-area
    kind: bound
    words: "... and across areas (cross-area mean 2.98 m → 3.88 m at ±45°)"
    table: tab:vigor-weak
    measure: {experiment: recipe-weak, dataset: vigor-like, split: test_cross, setting: ori45_t20_c2f, metric: loc_mean_m}
    before: {label: supervision=weak_2dof, name: 2-DoF weak, paper: 2.98}
    after: {label: supervision=weak_3dof, name: 3-DoF weak, paper: 3.88}
    why: "as on the same-area split"
  # tab:vigor-weak / tab:kitti-weak: what a wider orientation range costs under 2-DoF weak training
  - id: vigor-weak-2dof-orientation-cross-area
    kind: bound
    words: "Under ±180° orientation noise, CROSS reduces the mean localization error from about 15 m to around 3 m (2-DoF weak, cross-area: 2.98 m at ±45°, 3.19 m at ±180°)"
    table: tab:vigor-weak
    measure: {experiment: recipe-weak, dataset: vigor-like, split: test_cross, metric: loc_mean_m}
    before: {label: supervision=weak_2dof, setting: ori45_t20_c2f, name: "±45°", paper: 2.98}
    after: {label: supervision=weak_2dof, setting: ori180_t20_c2f, name: "±180°", paper: 3.19}
    why: "the median at ±180° is {explain} (±45°: docs/results.md, recipe-weak), so the wider yaw search costs translation on most samples, not only on those that flip their heading"
    explain: {experiment: recipe-weak, dataset: vigor-like, split: test_cross, setting: ori180_t20_c2f, metric: loc_median_m, label: supervision=weak_2dof}
  - id: vigor-weak-2dof-orientation-same-area
    kind: bound
    words: "... (2-DoF weak, same-area: 3.09 m at ±45°, 3.24 m at ±180°)"
    table: tab:vigor-weak
    measure: {experiment: recipe-weak, dataset: vigor-like, split: test_same, metric: loc_mean_m}
    before: {label: supervision=weak_2dof, setting: ori45_t20_c2f, name: "±45°", paper: 3.09}
    after: {label: supervision=weak_2dof, setting: ori180_t20_c2f, name: "±180°", paper: 3.24}
    why: "as on the cross-area split"
  - id: kitti-weak-2dof-orientation
    kind: bound
    words: "On KITTI, CROSS reduces the mean localization error under ±180° orientation noise to 7.93 m and 7.19 m on the cross-area and same-area splits (same-area 6.84 m at ±10°)"
    table: tab:kitti-weak
    measure: {experiment: supervision, dataset: kitti-like, split: test_same, metric: loc_mean_m}
    before: {label: supervision=weak_2dof, setting: ori10_t20_c2f, name: "±10°", paper: 6.84}
    after: {label: supervision=weak_2dof, setting: ori180_t20_c2f, name: "±180°", paper: 7.19}
    why: "kitti-like's 2-DoF weak models barely localize even at ±10° (median {explain} against the tile-centre prior's ~17 m; one seed in three never learned translation: docs/results.md, supervision), so the change is measured on models that mostly guess; the levers were ported from vigor-like, not tuned here"
    explain: {experiment: supervision, dataset: kitti-like, split: test_same, setting: ori10_t20_c2f, metric: loc_median_m, label: supervision=weak_2dof}
  - id: kitti-weak-3dof
    kind: bound
    words: "CROSS naturally extends to the more challenging 3-DoF weakly supervised setting ... and still outperforms the 2-DoF weakly supervised baselines (cross-area ±10°: 2-DoF 7.04 m → 3-DoF 9.01 m mean)"
    table: tab:kitti-weak
    measure: {experiment: supervision, dataset: kitti-like, split: test_cross, setting: ori10_t20_c2f, metric: loc_mean_m}
    before: {label: supervision=weak_2dof, name: 2-DoF weak, paper: 7.04}
    after: {label: supervision=weak_3dof, name: 3-DoF weak, paper: 9.01}
    why: "the order holds only between two models that do not localize: 3-DoF weak (seeds 0 and 1, 09d63e8's recipe, 2026-12-25) learns which tile a frame belongs to (rank loss ~0.1) but not where in it, its median (19.8 / 23.7 m) beyond always answering the tile centre (15.6 m) at every checkpoint, and 2-DoF weak is near that prior too (median 11.2 / 15.6 / 19.8 m); as on vigor-like, the 3-DoF ranking compares whole pairs only (docs/recipe.md, 'The weak max-pool')"
  # tab:ablation-semantic (VIGOR)
  - id: semantics-wo-sam
    words: "the cross-view semantic retrieval R@1 dropping from around 80 to below 50 [without SAM]"
    table: tab:ablation-semantic
    unit: ""                         # R@1 as a fraction (the paper's 76.89 % is 0.7689)
    better: higher
    measure: {experiment: semantics, dataset: vigor-like, analysis: semantics, row: trained, metric: r1_g2s}
    before: {label: full, name: CROSS, paper: 0.7689}
    after: {label: wo-sam, name: w/o SAM, paper: 0.4196}
    why: "the testbed's w/o SAM runs (2026-12-25, same dataset and seeds) retrieve better than CROSS's on each of the three seeds, not worse, but the seeds' spread of R@1 is wide (the semantics analysis, docs/results.md), so neither direction is shown"
  # tab:ablation-structure (KITTI)
  - id: structure-wo-3dga
    words: "Without explicit 3D grounding, ... the AbsRel error increasing from 0.183 to 0.792"
    table: tab:ablation-structure
    unit: ""
    measure: {experiment: structure, dataset: kitti-like, analysis: depth, row: model, metric: abs_rel}
    before: {label: full, name: CROSS, paper: 0.183}
    after: {label: wo-3dga, name: w/o 3DGA, paper: 0.792}
    why: "2D-2D matching never reads depth, so only the monocular term shapes it: AbsRel is higher without 3DGA on every seed (0.33 / 0.21 / 0.20 against 0.15 / 0.16 / 0.19 on test_same, and on test_cross), mostly in metric scale (median-aligned per image 0.18 +- 0.02 against 0.15 +- 0.03), but seed 0's scale miss (delta1 0.22) widens the spread past the change"
  - id: structure-wo-mono
    words: "removing only the monocular-guided loss mildly degrades the structure prediction accuracy"
    table: tab:ablation-structure
    unit: ""
    measure: {experiment: structure, dataset: kitti-like, analysis: depth, row: model, metric: abs_rel}
    before: {label: full, name: CROSS, paper: 0.183}
    after: {label: wo-mono, name: w/o mono, paper: 0.315}
    why: "without the monocular term only the ranking trains the depth, and only at the nodes it scores, while the analysis scores every pixel with exact depth: AbsRel is about three times CROSS's on every seed (0.52 / 0.43 / 0.54, and on test_cross), in shape as well as scale (median-aligned per image 0.51-0.73), so the loss is not mild here; localization pays too (test_same +-10 deg median 4.51 +- 1.56 against 2.36 +- 0.46 m, docs/results.md)"
  # tab:kitti-depth (KITTI, 2-DoF weak): the trained depth against the monocular prior
  - id: structure-weak-beats-prior
    words: "CROSS ... learns metric depth better than its monocular prior (AbsRel 0.285 → 0.235)"
    table: tab:kitti-depth
    unit: ""
    measure: {experiment: structure, dataset: kitti-like, analysis: depth, metric: abs_rel}
    before: {label: weak_2dof, row: mono_prior_metric, name: mono prior, paper: 0.285}
    after: {label: weak_2dof, row: model, name: CROSS 2-DoF weak, paper: 0.235}
    why: "both at their own metric scale (the paper's DA3 row is metric too); the simulated prior's per-image scale, log-uniform in [0.3, 3], is what the training corrects: median-aligned per image the prior's AbsRel is {explain}, better than the model's"
    explain: {experiment: structure, dataset: kitti-like, analysis: depth, label: weak_2dof, row: mono_prior, metric: abs_rel}
  # tab:ablation-geometry (KITTI, zero-shot ground-to-ground)
  - id: geometry-wo-hr
    words: "its zero-shot ground-to-ground localization error increasing from 1.01 m to 4.09 m [without hypothesis ranking]"
    table: tab:ablation-geometry
    measure: {experiment: geometry, dataset: kitti-like, split: test_cross, analysis: geometry, row: ground_to_ground, metric: loc_mean_m}
    before: {label: cross, name: CROSS, paper: 1.01}
    after: {label: wo-hr, name: w/o HR, paper: 4.09}
    why: "a regressed pose is tied to the ground-to-satellite transformation seen in training: on every seed CROSS's ranked score localizes the previous frame zero-shot far better than the satellite (mean 1.76 against 9.28 m), while w/o HR's regression does no better than against the satellite (9.52 against 9.90 m; the geometry analysis, docs/results.md); the gap exceeds the paper's because w/o HR here also localizes worse against the satellite (median 8.40 against 5.71 m)"
  # tab:noise (VIGOR same-area)
  - id: robustness-noise
    kind: bound
    words: "The mean localization error increases only mildly from 1.91 m to 2.92 m [from ±10 to ±40 m]"
    table: tab:noise
    measure: {experiment: robustness, dataset: vigor-like, metric: loc_mean_m}
    before: {label: default, setting: ori180_t10_exhaustive, name: "±10 m", paper: 1.91}
    after: {label: default, setting: ori180_t40_exhaustive, name: "±40 m", paper: 2.92}
    why: "a wider initial box holds more look-alike places for the search to confuse"
  # tab:efficiency (VIGOR same-area): the coarse-to-fine search and the input resolution
  - id: efficiency-c2f
    kind: bound
    words: "The coarse-to-fine search strategy significantly improves the inference efficiency of CROSS with only minor performance degradation (mean 2.34 m → 2.52 m)"
    table: tab:efficiency
    measure: {experiment: ablation, dataset: vigor-like, metric: loc_mean_m}
    before: {label: cross, setting: ori180_t20_exhaustive, name: exhaustive, paper: 2.34}
    after: {label: cross, setting: ori180_t20_c2f, name: c2f, paper: 2.52}
    why: "the ablation's CROSS runs searched both ways: 69696 hypotheses per sample exhaustive (33 × 33 × 64), 12248 c2f (17 × 17 × 32 seeds at 8 local maxima, then 3 levels of 5³)"
  - id: efficiency-c2f-orientation
    kind: bound
    words: "... and the mean orientation error from 4.28° to 4.96°"
    table: tab:efficiency
    unit: "°"
    measure: {experiment: ablation, dataset: vigor-like, metric: ori_mean_deg}
    before: {label: cross, setting: ori180_t20_exhaustive, name: exhaustive, paper: 4.28}
    after: {label: cross, setting: ori180_t20_c2f, name: c2f, paper: 4.96}
    why: "as for the translation"
  - id: efficiency-resolution
    kind: bound
    words: "When the input resolution is reduced from 1022 to ... 504, ... the mean localization error only gradually increases from 2.52 m to ... 2.82 m"
    table: tab:efficiency
    measure: {experiment: efficiency, dataset: vigor-like, setting: ori180_t20_c2f, metric: loc_mean_m}
    before: {label: ground_size=128x64, name: "128 × 64 (1022)", paper: 2.52}
    after: {label: ground_size=64x32, name: "64 × 32 (504)", paper: 2.82}
    why: "the satellite tile keeps its 128 px, so only the ground image's detail is halved"
# The paper's claims that compare CROSS with other methods, or that the testbed cannot measure
# in the paper's units: listed with the reason, so docs/claims.md covers every table.
untested:
  - words: "global matching methods such as SliceMatch and CCVPE generally achieve inferior performance ... CROSS consistently achieves stronger performance"
    table: "tab:kitti-full, tab:vigor-full"
    reason: "compares CROSS with other methods; the testbed implements CROSS only (its tables' other rows are out of scope)"
  - words: "CROSS-DINOv2 obtains a mean/median localization error of 3.24/2.00 m, clearly outperforming Loc² with 5.60/3.01 m; ... CROSS-DINOv3 further improves localization accuracy"
    table: tab:kitti-full
    reason: "other methods, and DINOv2 / DINOv3 backbones: the testbed trains its CPU CNN from random initialisation offline (a DINOv2 checkpoint can be given by path, but none ships)"
  - words: "the baselines ... break down under an initial orientation noise of ±180°, producing nearly random orientation errors around 90°"
    table: "tab:kitti-weak, tab:vigor-weak"
    reason: "G2SWeakly and GeoDistill are other methods"
  - words: "CROSS substantially improves semantic segmentation performance over DINOv3 in both viewpoints"
    table: tab:vigor-segmentation
    reason: "DINOv3 is another model; the semantics experiment measures the testbed's own segmentation against the exact labels (docs/results.md) and the w/o SAM claim above"
  - words: "CROSS substantially outperforms DINOv3 across all cross-view semantic consistency metrics"
    table: tab:vigor-semantic
    reason: "as for tab:vigor-segmentation"
  - words: "CROSS achieves the best performance on the ground-to-satellite localization task ... CROSS also transfers well to ground-to-ground matching ... substantially outperforming Loc², ... DA3 obtains the best ground-to-ground performance"
    table: tab:kitti-geometry
    reason: "compares with other methods (Loc², Depth Anything 3); the geometry experiment measures the testbed's own ground-to-ground error and the CROSS-internal w/o HR claim above"
  - words: "At an input resolution of 1022, it increases the speed from 6.6 FPS to 12.1 FPS; ... CROSS runs faster than Loc²"
    table: tab:efficiency
    reason: "frames per second on the paper's RTX 6000 Ada against 2 shared CPU cores are not one scale; each results.md gives the testbed's fps within one machine, and c2f's hypothesis count (12248 vs 69696) is the machine-free measure"
