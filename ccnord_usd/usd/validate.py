"""Validation of stages with every validator registered in usd-core's UsdValidation framework."""

from __future__ import annotations

from pathlib import Path

#: Validators that only apply to .usdz packages (ours are plain folders) are still run;
#: they report nothing for a non-package stage.


def validation_errors(stage_path: Path) -> list[str]:
    """Errors (not warnings) of all registered validators on the stage at ``stage_path``.

    Each entry is ``"<validator>: <message>"``.  An empty list means the stage passed.
    """
    from pxr import Usd, UsdValidation

    import ccnord_usd  # noqa: F401  (schemas registered)

    stage = Usd.Stage.Open(str(stage_path))
    if stage is None:
        return [f"{stage_path}: cannot open"]
    registry = UsdValidation.ValidationRegistry()
    validators = registry.GetOrLoadAllValidators()
    context = UsdValidation.ValidationContext(validators)
    out = []
    for err in context.Validate(stage):
        if err.GetType() == UsdValidation.ValidationErrorType.Error:
            name = err.GetValidator().GetMetadata().name if err.GetValidator() else "?"
            out.append(f"{name}: {err.GetMessage()}")
    return sorted(out)
