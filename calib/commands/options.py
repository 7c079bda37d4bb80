"""Shared command-line options, derived from what the friction laws declare.

Every parameter of every registered law becomes an option ``--<name>`` (underscores
as dashes) taking an SI number or a quantity with units; its help text, quantity and
default come from the law's :class:`calib.laws.ParameterSpec`. A law with per-state
parameters (``state_parameters``, e.g. b and Dc of the dry rate-and-state laws) takes
them as comma-separated lists, one value per state variable (``--b 0.01,0.005``): the
lengths of the lists choose the number of state variables (:func:`law_from_args`).
"""

from __future__ import annotations

import argparse
import contextlib
import sys

#: extra spellings of parameter options kept from earlier versions
OPTION_ALIASES = {"theta_M": ("--theta-max",)}


def law_choices(observable: str | None = None) -> list[str]:
    """Names of the registered laws (that predict ``observable``, if given)."""
    from calib.laws import available_laws, get_law

    return [n for n in available_laws() if observable is None or get_law(n).supports(observable)]


def record_argument(parser, *args, **kwargs):
    """``parser.add_argument`` that also remembers the action, to rebuild the command
    line (:func:`command_line`); the parser needs ``set_defaults(_actions=[])``."""
    action = parser.add_argument(*args, **kwargs)
    parser.get_default("_actions").append(action)
    return action


def command_line(words: list[str], args: argparse.Namespace) -> str:
    """The command, rebuilt from the parsed options (every recorded option with a value)."""
    import shlex

    out = list(words)
    for action in getattr(args, "_actions", ()):
        value = getattr(args, action.dest, None)
        if value is None or value is False:
            continue
        flag = action.option_strings[0]
        if value is True:
            out.append(flag)
        elif isinstance(value, list) and action.nargs is None:
            for v in value:
                out += [flag, str(v)]
        elif isinstance(value, list):
            out += [flag, *map(str, value)]
        else:
            out += [flag, str(value)]
    return shlex.join(out)


def _specs(laws=None):
    """Parameter specs by name over ``laws`` (default: every registered law)."""
    return {name: group[0][1] for name, group in _spec_groups(laws).items()}


def _spec_groups(laws=None) -> dict[str, list]:
    """name -> [(law names, spec)] over ``laws``: one entry per distinct meaning (a name
    such as ``mass`` is a mass in one family and a mass per unit normal load in another)."""
    from calib.laws import get_law

    groups: dict[str, list] = {}
    for name in laws or law_choices():
        for s in get_law(name).specs:
            entries = groups.setdefault(s.name, [])
            for entry in entries:
                if (entry[1].quantity, entry[1].description) == (s.quantity, s.description):
                    entry[0].append(name)
                    break
            else:
                entries.append(([name], s))
    return groups


def _help(name: str, group: list, per_state: bool) -> str:
    def one(spec) -> str:
        unit = f" [{spec.unit}]" if spec.unit else ""
        default = "" if spec.default is None else f"; default {spec.default:g}{unit}"
        return f"{spec.description.replace('{i}', '1')}{unit if not default else ''}{default}"

    if len(group) == 1:
        text = one(group[0][1])
    else:
        text = "; ".join(f"{', '.join(laws)}: {one(spec)}" for laws, spec in group)
    if per_state:
        text = text.replace(" of state variable 1", "")
        text += f" (a comma-separated list, one per state variable: {name}, {name}2, ...)"
    return text


def option_name(name: str) -> str:
    return "--" + name.replace("_", "-")


def add_parameter_options(
    parser: argparse.ArgumentParser, *, laws=None, skip=(), record: bool = False
) -> None:
    """One option per law parameter (SI number or quantity with units); ``record``
    remembers them for :func:`command_line`."""
    group = parser.add_argument_group(
        "law parameters (SI numbers or quantities with units; defaults: each law's own)"
    )
    from calib.laws import get_law

    recorded = parser.get_default("_actions") if record else None
    per_state = {
        p for name in laws or law_choices() for p in getattr(get_law(name), "state_parameters", ())
    }
    for name, entries in _spec_groups(laws).items():
        if name in skip:
            continue
        action = group.add_argument(
            option_name(name),
            *OPTION_ALIASES.get(name, ()),
            dest=f"param_{name}",
            metavar="Q[,Q...]" if name in per_state else "Q",
            help=_help(name, entries, name in per_state),
        )
        if recorded is not None:
            recorded.append(action)


def _given(args: argparse.Namespace) -> dict[str, str]:
    return {
        key[len("param_") :]: text
        for key, text in vars(args).items()
        if key.startswith("param_") and text is not None
    }


def _items(text: str) -> list[str]:
    return [part.strip() for part in str(text).split(",")]


def law_from_args(args: argparse.Namespace, name: str | None = None):
    """The law of ``--model`` (or ``name``), with as many state variables as its
    per-state list options give (``--b 0.01,0.005 --Dc 10um,50um``: two).

    Raises InputError when the lists differ in length.
    """
    from calib.errors import InputError
    from calib.laws import get_law

    law = get_law(name if name is not None else args.model)
    per_state = getattr(law, "state_parameters", ())
    if not per_state:
        return law
    given = _given(args)
    lengths = {p: len(_items(given[p])) for p in per_state if p in given}
    if len(set(lengths.values())) > 1:
        raise InputError(
            "the per-state lists must have one value per state variable each, got "
            + ", ".join(f"{option_name(p)} {n}" for p, n in lengths.items())
        )
    states = next(iter(lengths.values()), law.states)
    return law if states == law.states else law.with_states(states)


def parameter_values(args: argparse.Namespace, law) -> dict[str, float]:
    """The parameter values given on the command line for ``law`` (SI); a per-state
    option's list gives b, b2, ... (see :func:`law_from_args`). A bare number is taken
    in SI units, with a note on stderr naming the unit."""
    from calib.errors import InputError

    values = {}
    names = {s.name: s for s in law.specs}
    per_state = getattr(law, "state_parameters", ())
    problems = []
    for name, text in _given(args).items():
        if name in per_state:
            parts = _items(text)
            if len(parts) != law.states:
                problems.append(
                    f"{option_name(name)}: {len(parts)} value(s) for {law.states} state variable(s)"
                )
                continue
            for i, part in enumerate(parts):
                full = law.state_name(name, i)
                try:
                    values[full] = parse_option_quantity(
                        part, names[full].quantity, f"{option_name(name)} (#{i + 1})"
                    )
                except InputError as exc:
                    problems.append(str(exc))
            continue
        spec = names.get(name)
        if spec is None:
            problems.append(
                f"{option_name(name)} is not a parameter of law {law.key} (its parameters: "
                + ", ".join(names)
                + ")"
            )
            continue
        try:
            values[name] = parse_option_quantity(text, spec.quantity, option_name(name))
        except InputError as exc:
            problems.append(str(exc))
    if problems:
        raise InputError("; ".join(problems))
    return values


def parameters_from_args(args: argparse.Namespace, law):
    """The law's validated parameters from the options (unset ones: defaults), in the
    law family's own form (e.g. FrictionParameters)."""
    values = law.parameter_set(parameter_values(args, law))
    typed = getattr(law, "family_parameters", None)
    return typed(values) if typed is not None else values


def parse_models(text: str | None) -> tuple[str, ...] | None:
    """'I,II' (or 'both') -> ('I', 'II'); None stays None (the default laws)."""
    if text is None:
        return None
    from calib.errors import InputError
    from calib.laws import get_law

    if text.strip().lower() == "both":
        text = "I,II"
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise InputError("--model: give at least one law")
    return tuple(get_law(n).key for n in names)


def parse_whole_numbers(text: str, name: str) -> tuple[int, ...]:
    """'1,2' -> (1, 2); anything else than whole numbers >= 1 is an InputError."""
    from calib.errors import InputError

    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    if not parts or not all(p.isascii() and p.isdigit() and int(p) >= 1 for p in parts):
        raise InputError(f"{name} {text!r}: give whole numbers >= 1, comma-separated (e.g. '1,2')")
    return tuple(int(p) for p in parts)


def parse_fixed(items, laws=None) -> dict[str, float]:
    """``--fix NAME=Q`` options -> {name: SI value}, each quantity parsed as the
    parameter's spec among ``laws`` (default: every law) says."""
    from calib.errors import InputError
    from calib.observables import NUISANCE_SPECS

    out: dict[str, float] = {}
    groups = _spec_groups(laws)
    for item in items or ():
        name, sep, text = str(item).partition("=")
        name, text = name.strip(), text.strip()
        if not sep or not name or not text:
            raise InputError(f"--fix {item!r}: give NAME=VALUE, e.g. --fix k=0.005/um")
        entries = groups.get(name) or _spec_groups().get(name)  # e.g. Dc2 of aging-2sv
        if entries is None and name in NUISANCE_SPECS:  # of the data's noise model
            entries = [([], NUISANCE_SPECS[name])]
        if entries is None:
            raise InputError(
                f"--fix {name}: not a parameter of "
                + (", ".join(laws) if laws else "any law")
                + f" or of a noise model (known: {', '.join(sorted(groups))}; "
                + f"noise: {', '.join(sorted(NUISANCE_SPECS))})"
            )
        quantities = {spec.quantity for _, spec in entries}
        if len(quantities) > 1:
            raise InputError(
                f"--fix {name}: a different quantity in different laws ("
                + "; ".join(f"{', '.join(ls)}: {spec.quantity}" for ls, spec in entries)
                + "); choose the laws with --model"
            )
        if name in out:
            raise InputError(f"--fix {name} given twice")
        out[name] = parse_option_quantity(text, quantities.pop(), f"--fix {name}")
    return out


def fit_settings_from(**values):
    """FitSettings, with validation errors as one InputError naming each option."""
    from pydantic import ValidationError

    from calib.errors import InputError
    from calib.fitting import FitSettings

    try:
        return FitSettings(**values)
    except ValidationError as exc:
        raise InputError(
            "; ".join(
                f"--{'.'.join(str(p) for p in e['loc']).replace('_', '-')}: {e['msg']}"
                for e in exc.errors()
            )
        ) from None


def is_bare_number(text) -> bool:
    """Whether an option value is a number without a unit (``"3000"``, ``"-2e3"``)."""
    import re

    return re.fullmatch(r"\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\s*", str(text)) is not None


def note_si(name: str, text: str, quantity: str) -> None:
    """Say on stderr that a bare number was taken in SI units (one line, as the files warn)."""
    import sys

    from calib.units import SI_UNITS

    si = SI_UNITS[quantity]
    if si:
        print(
            f"calib: note: {name} {text.strip()} has no unit; taken as SI ({si})", file=sys.stderr
        )


def parse_option_quantity(text, quantity: str, name: str) -> float:
    """An option's quantity in SI: ``"3.5 kN/m"``, or a bare number taken as SI (with a
    note on stderr naming the unit assumed)."""
    from calib.units import parse_quantity

    value = parse_quantity(text, quantity, name=name)
    if is_bare_number(text):
        note_si(name, str(text), quantity)
    return value


def parse_quantity_list(values, quantity: str, name: str) -> list[float]:
    """Comma-separated quantities (or repeated options) in SI. Items must all have units
    or all be bare numbers (SI, noted on stderr): in ``"3,5 kN/m"`` the bare ``3`` is
    an error, not 3 N/m next to 5 kN/m."""
    from calib.errors import InputError
    from calib.units import parse_quantity

    parts = [p.strip() for value in values for p in str(value).split(",") if p.strip()]
    if not parts:
        raise InputError(f"{name}: give at least one value")
    bare = [p for p in parts if is_bare_number(p)]
    if bare and len(bare) < len(parts):
        with_unit = next(p for p in parts if not is_bare_number(p))
        unit = with_unit.split(None, 1)[1] if len(with_unit.split(None, 1)) > 1 else ""
        joined = ",".join(parts)
        hint = ""
        if len(parts) == 2 and bare[0] == parts[0] and bare[0].isdigit():
            number = with_unit.split(None, 1)[0]
            if number.isdigit():
                hint = (
                    f" (or did you mean {bare[0]}.{number} {unit}? the decimal mark is '.', "
                    "and ',' separates items)"
                )
        raise InputError(
            f"{name} {joined!r}: item {bare[0]!r} has no unit while {with_unit!r} has one; "
            f"give every item its unit, e.g. '"
            + ",".join(f"{p} {unit}" if p in bare else p for p in parts)
            + "'"
            + hint
        )
    out = [parse_quantity(p, quantity, name=name) for p in parts]
    if bare:
        note_si(name, ",".join(parts), quantity)
    return out


def parse_stiffnesses(values: list[str]) -> list[float]:
    """'3.5 kN/m,35 kN/m' (or repeated options) -> [3500.0, 35000.0] in N/m.

    Bare numbers are N/m (noted on stderr); a list that mixes bare numbers and items
    with units is an error.
    """
    from calib.errors import InputError

    out = parse_quantity_list(values, "stiffness", "--k")
    for value, k in zip(
        [p.strip() for v in values for p in str(v).split(",") if p.strip()], out, strict=True
    ):
        if not k > 0:
            raise InputError(f"--k: stiffness must be positive, got {value!r}")
    return out


COLUMNS_HELP = (
    "which column holds which field, for files whose column names calib does not know: "
    "FIELD=COLUMN[,...], the column by name or as #N (its position), optionally with a "
    "unit that may start with a scale, e.g. 't=Time,disp=LVDT[mm],mu=Friction' or "
    "'disp=ch2[0.25 um]'. Fields: t, disp, vel, mu, tau (shear stress), sigma_n, "
    "thickness, or a column of calib's tables (k, Vc, Vc_err, stop_time, spike, ...)"
)


def add_columns_option(parser: argparse.ArgumentParser) -> None:
    """``--columns MAP`` (may be repeated), ``--format NAME``, ``--encoding NAME`` and
    ``--rows A:B`` for commands that read files (see :func:`reading_options`)."""
    parser.add_argument("--columns", action="append", metavar="MAP", help=COLUMNS_HELP)
    parser.add_argument(
        "--format",
        metavar="NAME",
        help="read the files as this format (calib-csv, delimited, xlook) instead of the "
        "one recognised",
    )
    parser.add_argument(
        "--encoding",
        metavar="NAME",
        help="the text encoding of the files (utf-8, utf-16, cp1252, latin-1...); by default "
        "detected: a byte-order mark, then UTF-8, UTF-16 (by its NUL bytes), cp1252/Latin-1",
    )
    parser.add_argument(
        "--rows",
        metavar="A:B",
        help="use only these data rows: 1-based, both ends included, e.g. '600:84000', "
        "'600:' or '1:10,20:30'. Data rows are counted from the first line after the column "
        "line (and a units line) that is neither blank nor a # comment; records of a binary "
        "file. Rows a friction record cannot use (normal stress <= 0, a repeated or "
        "out-of-order time) are left out anyway, with a warning naming them",
    )


def add_reduce_option(parser: argparse.ArgumentParser) -> None:
    """``--reduce RECIPE``: read each file as a raw record and reduce it by RECIPE."""
    parser.add_argument(
        "--reduce",
        metavar="RECIPE",
        help="read each file as a raw record (e.g. xlook channels in ADC bits) and reduce "
        "it by RECIPE, a TOML recipe or an xlook reduction script (see 'calib reduce "
        "--help'); the recipe and the raw file's sha256 go into the provenance",
    )


def parse_columns_option(values) -> dict | None:
    """The ``--columns`` values (a string or a list of them, as argparse gives) as a
    mapping field -> :class:`calib.io.ColumnRef`, or None when not given.

    Raises
    ------
    InputError
        Listing every entry that cannot be read.
    """
    from calib.io.columns import parse_column_mapping

    if values is None:
        return None
    if isinstance(values, str):
        values = [values]
    out: dict = {}
    for value in values:
        for field, ref in parse_column_mapping(value, name="--columns").items():
            if field in out:
                from calib.errors import InputError

                raise InputError(f"--columns: field {field!r} is mapped twice")
            out[field] = ref
    return out or None


def reading_options(args: argparse.Namespace) -> dict:
    """The keywords of :func:`calib.io.load_file` from the options of
    :func:`add_columns_option` and :func:`add_reduce_option`: ``columns``, ``format``,
    ``encoding``, ``rows``, ``reduce``."""
    from calib.io.raw import parse_row_selection

    return {
        "columns": parse_columns_option(getattr(args, "columns", None)),
        "format": getattr(args, "format", None),
        "encoding": getattr(args, "encoding", None),
        "rows": parse_row_selection(getattr(args, "rows", None)),
        "reduce": getattr(args, "reduce", None),
    }


class _Bars:
    """A progress callback that draws one tqdm bar per label on a terminal.

    Several labels may advance at once (laws on parallel workers): a bar closes when it
    is complete, or when a new label starts and it has not moved for :attr:`STALE`
    seconds (a stage that stopped early, e.g. a converged sampler).
    """

    STALE = 1.0

    def __init__(self):
        self.bars = {}
        self.moved = {}
        self.positions = {}  # label -> terminal line, the lowest free one

    def __call__(self, label: str, done: int, total: int) -> None:
        import time

        from tqdm.auto import tqdm

        now = time.monotonic()
        bar = self.bars.get(label)
        if bar is None:
            for other in [k for k, t in self.moved.items() if now - t > self.STALE]:
                self._close(other)
            taken = set(self.positions.values())
            free = next(p for p in range(len(taken) + 1) if p not in taken)
            bar = tqdm(total=total, initial=done, desc=label, leave=False, position=free)
            self.positions[label] = free
            self.bars[label] = bar
        else:
            bar.update(done - bar.n)
        self.moved[label] = now
        if done >= total:
            self._close(label)

    def _close(self, label: str) -> None:
        self.bars.pop(label).close()
        self.moved.pop(label, None)
        self.positions.pop(label, None)

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()


@contextlib.contextmanager
def progress_reporter(enabled: bool = True):
    """Stage lines on stderr (logging) and, on a terminal, progress bars.

    Yields the progress callback for :func:`calib.fitting.run_fit` (None when disabled or
    when stderr is not a terminal).
    """
    import logging
    import time
    import warnings

    from calib.errors import CalibWarning

    logger = logging.getLogger("calib")
    start = time.perf_counter()

    class _Format(logging.Formatter):
        def format(self, record):
            if record.levelno >= logging.WARNING:
                return f"warning: {record.getMessage()}"
            return f"[{time.perf_counter() - start:6.1f} s] {record.getMessage()}"

    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Format())
    handler.setLevel(logging.INFO if enabled else logging.WARNING)
    logger.addHandler(handler)
    old_level = logger.level
    logger.setLevel(logging.INFO)
    bars = _Bars() if enabled and sys.stderr.isatty() else None
    try:
        with warnings.catch_warnings(), _compile_notices(logger if enabled else None):
            # the same messages reach the terminal through logging
            warnings.simplefilter("ignore", CalibWarning)
            yield bars
    finally:
        if bars is not None:
            bars.close()
        logger.removeHandler(handler)
        logger.setLevel(old_level)


@contextlib.contextmanager
def _compile_notices(logger):
    """A line on stderr when numba compiles one of calib's kernels (after a fresh
    install, before its machine code is cached on disk), and how long it took: a first
    run is slow for that reason, and says so (numba's event API, ``numba:compile``)."""
    if logger is None:
        yield
        return
    import time

    from numba.core import event

    class _Listener(event.Listener):
        depth = 0

        def on_start(self, ev):
            self.depth += 1
            if self.depth == 1:
                self.name = _compiled_name(ev)
                self.t0 = time.perf_counter()
                logger.info("compiling %s (once: the machine code is cached on disk)", self.name)

        def on_end(self, ev):
            self.depth -= 1
            if self.depth == 0:
                logger.info("compiled %s in %.0f s", self.name, time.perf_counter() - self.t0)

    listener = _Listener()
    event.register("numba:compile", listener)
    try:
        yield
    finally:
        event.unregister("numba:compile", listener)


def _compiled_name(ev) -> str:
    dispatcher = ev.data.get("dispatcher")
    func = getattr(dispatcher, "py_func", None)
    if func is None:
        return "a kernel"
    return f"{func.__module__.removeprefix('calib.')}.{func.__qualname__}"
