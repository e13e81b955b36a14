"""The run-settings options, generated from ``RunSettings``'s field metadata.

Each field is one option: ``--<name>`` (``_`` -> ``-``), for a boolean that is
on by default ``--no-<name>``, and the aliases in its metadata; its default is
the field's, its check ``RunSettings.__post_init__`` (``settings_of``); a numeric field's
type is its ``calib_lib.values.Number`` (the option's text is checked as it is parsed).
``the_out``: the declared outputs (``set_defaults(outputs=...)``) of a command
that writes at or below its ``--out`` only.
"""

from __future__ import annotations

from dataclasses import Field, fields

from calib_lib.workbook.settings import RunSettings

GROUP = "run settings (RunSettings; notebook parameters of the same names)"
CHECKED = ("protocol", "cv", "seed")  # calib check forms the held-out protocol's folds


def flags(field: Field) -> list[str]:
    """The option strings of a settings field: its flag, then its aliases."""
    name = field.name.replace("_", "-")
    flag = f"--no-{name}" if field.default is True else f"--{name}"
    return [flag, *field.metadata.get("aliases", ())]


def takes(command: str, field: Field) -> bool:
    """Whether ``command`` has the field's option: run, report and batch all of them, fit
    those marked ``fit``, sync the synchronisation settings, check those and the held-out
    protocol's (protocol, cv, seed)."""
    if command == "fit":
        return bool(field.metadata.get("fit"))
    if command == "sync":
        return "sync" in field.metadata
    if command == "check":
        return "sync" in field.metadata or field.name in CHECKED
    return True


def the_out(args) -> list:
    """The declared outputs of a command that writes only at or below ``--out``."""
    return [args.out]


def add_settings(parser, command: str) -> None:
    """The options of the settings that ``command`` takes, as one group of ``parser``."""
    group = parser.add_argument_group(GROUP)
    for field in fields(RunSettings):
        if not takes(command, field):
            continue
        help = field.metadata["help"]
        if isinstance(field.default, bool):
            action = "store_false" if field.default else "store_true"
            if field.default:
                help = f"without {help}"
            group.add_argument(*flags(field), dest=field.name, action=action, help=help)
            continue
        shown = field.default
        if isinstance(shown, tuple):
            shown = ",".join(str(v) for v in shown)
        extra = {k: field.metadata[k] for k in ("choices", "metavar") if k in field.metadata}
        group.add_argument(
            *flags(field),
            dest=field.name,
            type=field.metadata.get("type", type(field.default)),
            default=field.default,
            help=f"{help} (default {shown})" if shown != "" else help,
            **extra,
        )


def settings_of(args) -> RunSettings:
    """RunSettings from the parsed options (those the command has; the rest keep their
    defaults)."""
    given = {f.name: getattr(args, f.name) for f in fields(RunSettings) if hasattr(args, f.name)}
    return RunSettings(**given)
