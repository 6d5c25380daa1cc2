"""Old home of the training loop, kept so that code importing ``medoe.train.runner`` (or ``medoe.runner``) keeps
working: the config is ``train.config``, devices ``train.devices``, the loop ``train.loop``, the steppers
``train.steppers``, and the trainers by name ``train.trainers``."""

from ..envs.build import build_env  # noqa: F401
from .config import *  # noqa: F401,F403
from .config import ADDED_FIELDS, config_value, default_out_dir, per_point, point_label  # noqa: F401
from .devices import DEFAULT_BLOCK, map_runs, resolve_batching, resolve_block, select_devices  # noqa: F401
from .loop import PopulationTrainer, StopRequest, load_checkpoint, unreadable_reason  # noqa: F401
from .trainers import Trainer  # noqa: F401
