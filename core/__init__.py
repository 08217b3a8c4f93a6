"""camnet core: camera-network design models and optimisers, pure Python on numpy and scipy.

Never imports bpy, mathutils or gpu; the add-on bundles this package and imports it relatively.
"""
from .accuracy import AccuracyModel, CameraBatch, Ellipsoids, NetworkResult, ellipsoids
from .camera import Intrinsics, look_at_rotation
from .errors import InputError
from .noise import NoiseModel, incidence_sigma
from .placement import ViewingSphere
from .problems import AccuracyProblem
from .targets import Targets

__version__ = "0.1.0"

__all__ = ["AccuracyModel", "AccuracyProblem", "CameraBatch", "Ellipsoids", "InputError", "Intrinsics",
           "NetworkResult", "NoiseModel", "Targets", "ViewingSphere", "ellipsoids", "incidence_sigma",
           "look_at_rotation", "__version__"]
