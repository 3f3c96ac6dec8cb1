"""Robot blocks: the planar arm, its controllers, the momentum observer and contacts."""

from . import contact, control, observer, plant  # noqa: F401
from . import collision, trajectory, wall  # noqa: F401
