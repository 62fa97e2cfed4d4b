"""``build-fmu``: the track FMUs (PythonFMU, native C FMI 2.0 and 3.0); the bay FMUs of
``--support discrete`` are built by :mod:`railtrack.cli.rolling`, the multi-port FMUs of
several wheels by :mod:`railtrack.cli.wheels`."""
from .checks import check_fmu_outputs
from .output import emit

__all__ = ["cmd_build_fmu"]


def cmd_build_fmu(args):
    from ..fmu.build import DEFAULT_OUT, build_fmus
    if getattr(args, "support", "continuous") == "discrete" or getattr(args, "beam", None):
        from .rolling import build_bay
        return build_bay(args, emit)
    check_fmu_outputs(args.out or DEFAULT_OUT)
    built = build_fmus(args.out or DEFAULT_OUT, args.params,
                       me_load_filter=getattr(args, "model_exchange_load_filter", False))
    emit(args, {k: str(v) for k, v in built.items()}, "\n".join(map(str, built.values())))
