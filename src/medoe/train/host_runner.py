"""Old home of the host-stepped trainers, kept so that code importing ``medoe.train.host_runner`` keeps working:
the steppers are ``train.steppers.host``, the trainers by name ``train.trainers``."""

from .steppers.host import HostQMIXStepper, HostRunState, HostStepper  # noqa: F401
from .trainers import HostQMIXTrainer, HostTrainer  # noqa: F401
