from cross.models.cross_model import CrossModel, GroundMaps, Prepared

__all__ = ["CrossModel", "GroundMaps", "Prepared"]
