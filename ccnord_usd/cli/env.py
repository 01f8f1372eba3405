"""``ccnord env``: the environment lines a USD application needs to see the project's schemas.

Without them usdview, Blender, Houdini or a plain ``pxr`` script open a stage with
``apiSchemas`` authored but ``GetAppliedSchemas() == []``: the codeless schema
plug-in is only registered by ``import ccnord_usd``.  Use::

    eval "$(ccnord env)"        # POSIX shells
    usdview stage.usda
"""

from __future__ import annotations

import argparse
import shlex


def format_env(variables: dict[str, str], shell: str = "sh") -> str:
    """Render ``variables`` as shell lines: ``export NAME='value'`` (sh) or ``$env:NAME = 'value'`` (powershell)."""
    lines = []
    for name, value in variables.items():
        if shell == "powershell":
            lines.append(f"$env:{name} = '" + value.replace("'", "''") + "'")
        else:
            lines.append(f"export {name}={shlex.quote(value)}")
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    from ccnord_usd.usd_schemas import plugin_env

    print(format_env(plugin_env(), args.shell))
    return 0


def register(subparsers) -> None:
    """Add the ``env`` sub-command."""
    p = subparsers.add_parser("env", help="print the environment lines (PXR_PLUGINPATH_NAME) USD applications need for the ccnord schemas",
                              description="Print, in shell syntax, the environment a USD application (usdview, Blender, "
                                          "a plain pxr script) needs to know the ccnord schemas: eval \"$(ccnord env)\".")
    p.add_argument("--shell", choices=("sh", "powershell"), default="sh", help="syntax of the lines (default: sh)")
    p.set_defaults(func=_run)
