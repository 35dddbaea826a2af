"""Semantic class table of SPEC section 2. Ids never change meaning."""

VOID, ROAD, DEVELOPED, BUILDING, TREE, TERRAIN, VEHICLE = range(7)

CLASSES: dict[int, str] = {
    VOID: "void",
    ROAD: "road",
    DEVELOPED: "developed",
    BUILDING: "building",
    TREE: "tree",
    TERRAIN: "terrain",
    VEHICLE: "vehicle",
}

# Classes that may differ between the ground and the satellite capture.
TRANSIENT_CLASSES = frozenset({VEHICLE})

# The paper's four classes for semantic-consistency and segmentation analyses (SPEC section 5).
ANALYSIS_CLASSES = (ROAD, BUILDING, TREE, DEVELOPED)
