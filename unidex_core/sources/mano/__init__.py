"""A small numpy MANO hand layer that reads the official ``MANO_{RIGHT,LEFT}.pkl`` without chumpy.

MANO (Romero et al. 2017) is licence-restricted: the library never ships it. Users download
``mano_v1_2.zip`` from https://mano.is.tue.mpg.de (free registration, MANO licence), unpack it and
point UniDex at the folder that holds ``MANO_RIGHT.pkl`` / ``MANO_LEFT.pkl`` with ``--mano-dir DIR``
or the environment variable ``UNIDEX_MANO_DIR``.

The official pickles were written by Python 2 with chumpy arrays (``chumpy.ch.Ch``) and a scipy
sparse ``J_regressor``. :func:`load_mano_model` unpickles them with a restricted unpickler that maps
chumpy and scipy-sparse classes to tiny stand-ins and pulls the plain arrays out, so neither chumpy
nor scipy is needed at run time. It, and :func:`read_param_pickle` for the datasets' MANO parameter
pickles, resolve only an exact allow-list of globals (numpy array reconstruction, plain containers,
torch tensor rebuilding for TACO); any other global (``torch.save``, ``os.system``, ``builtins.eval``
...) is refused with :class:`RefusedGlobalError` before anything in the file runs.

Output conventions (differ from manopth, which returns millimetres):

* metres;
* 21 keypoints in the library order: wrist 0, thumb 1-4, index 5-8, middle 9-12, ring 13-16,
  little 17-20 (tips 4, 8, 12, 16, 20). The 16 MANO joints are re-ordered and the five fingertips
  are the standard tip vertices (thumb 745, index 317, middle 444 (445 on the left), ring 556,
  little 673);
* ``T_params_wrist``: the pose of the MANO wrist frame (rotation = global orient, origin = wrist
  joint) in the frame the parameters live in (camera frame for HOI4D, mocap world for TACO).

The package's modules: :mod:`.model` (finding and reading the MANO files), :mod:`.unpickle`
(the restricted unpickler, also for datasets' parameter pickles) and :mod:`.layer` (forward
kinematics).

Layer settings differ per dataset (see ``docs/sources.md``): ``flat_hand_mean`` (manopth default
True), ``use_pca`` / ``ncomps``, ``center_idx`` (TACO uses 0: the wrist sits at ``trans``).
"""

from unidex_core.sources.mano.layer import (
    MANO_TO_UNIFIED,
    TIP_VERTICES,
    ManoLayer,
    ManoOutput,
    axis_angle_to_matrix,
    mano_frames,
    mano_layer,
)
from unidex_core.sources.mano.model import (
    ENV_MANO_DIR,
    MANO_URL,
    ManoModel,
    ManoNotFoundError,
    as_float_array,
    load_mano_model,
    mano_hand_problems,
    mano_side_problems,
    resolve_mano_dir,
)
from unidex_core.sources.mano.unpickle import TORCH_GLOBALS, RefusedGlobalError, read_param_pickle

__all__ = [
    "ENV_MANO_DIR",
    "MANO_URL",
    "MANO_TO_UNIFIED",
    "TIP_VERTICES",
    "ManoNotFoundError",
    "ManoModel",
    "ManoOutput",
    "ManoLayer",
    "resolve_mano_dir",
    "load_mano_model",
    "mano_hand_problems",
    "mano_side_problems",
    "mano_layer",
    "mano_frames",
    "axis_angle_to_matrix",
    "read_param_pickle",
    "as_float_array",
    "RefusedGlobalError",
    "TORCH_GLOBALS",
]
