"""Plant models: crane (double pendulum on a cart), beam (FEM cantilever on a cart),
joint (elastic joint with a cubic spring), hoist (the crane hoisting while it travels:
two inputs)."""
from ..errors import InputError
from .base import Parameter, Plant, SwayOutput
from .beam import Beam
from .crane import Crane
from .hoist import Hoist
from .joint import Joint

MODELS = {"crane": Crane, "beam": Beam, "joint": Joint, "hoist": Hoist}


def make_plant(model: str, **options) -> Plant:
    """Build a model by name with structural options (``elements``, ``lag``,
    ``damping``: every model's opt-in viscous damping)."""
    if model not in MODELS:
        raise InputError("model", f"unknown model {model!r}; known: {', '.join(MODELS)}")
    try:
        return MODELS[model](**options)
    except TypeError as exc:
        raise InputError("model_options", f"{model}: {exc}") from None


__all__ = ["Parameter", "Plant", "SwayOutput", "Crane", "Beam", "Joint", "Hoist", "MODELS",
           "make_plant"]
