"""A program file (``rtcore run CONFIG --program moves.yaml``): the moves a robot programmer
writes, one per list item, validated when loaded (planners.moves.spec, the parser of the
commands and of a block's ``program`` param), every error naming the file, the key path and the
reason (``moves.yaml: [2].move_c.via: expected 3 finite numbers``)::

    - move_j: {q: [-1.24, -0.04, -1.61, -1.58, 0.33, 1.58], speed: 0.5}
    - move_l: {position: [-0.25, 0.83, 1.166726], speed: 0.4}
    - move_c: {via: [-0.32, 0.83, 1.08], position: [-0.25, 0.83, 0.99]}

A mapping ``{program: [...]}`` is read the same. The program goes to the pipeline's Cartesian
block (``cartesian_tss`` or ``sas``) as its ``program`` param, replacing the config's own; the
block then checks each move from where the one before ends (reachability, singularities) and
refuses the run with the move's key if one cannot be executed.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path


from planners.moves.spec import parse_program
from rtcore.config import RunConfig, parse_yaml
from rtcore.contracts.errors import ConfigError, ParamError

#: block types that execute a program (planners.tss.cartesian_block, planners.sas.block)
PROGRAM_BLOCKS = ("cartesian_tss", "sas")


def load_program(path: str | Path, cfg: RunConfig) -> list:
    """The file's moves as their YAML items, each validated for ``cfg``'s target."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(source, "", f"cannot read: {exc.strerror or exc}") from exc
    raw = parse_yaml(text, source)
    prefix = ""
    if isinstance(raw, dict):
        if set(raw) != {"program"}:
            raise ConfigError(source, "", "expected a list of moves, or a mapping with the one key 'program'")
        raw, prefix = raw["program"], "program"
    t = cfg.target
    try:
        parse_program(raw, t.n, (t.position_min, t.position_max))
    except ParamError as exc:
        raise exc.within(source, prefix) from exc
    if not raw:
        raise ConfigError(source, prefix, "the program has no moves")
    return raw


def with_program(cfg: RunConfig, path: str | Path) -> RunConfig:
    """``cfg`` with the program of the file ``path`` on its Cartesian block."""
    moves = load_program(path, cfg)
    for i, spec in enumerate(cfg.pipeline):
        if spec.type in PROGRAM_BLOCKS:
            params = {**spec.params, "program": moves}
            params.pop("time_law", None)     # a program's time-law is each move's, rest to rest
            blocks = list(cfg.pipeline)
            blocks[i] = dataclasses.replace(spec, params=params)
            return dataclasses.replace(cfg, pipeline=tuple(blocks))
    raise ConfigError(cfg.source, "pipeline", f"no block executes a program (one of type {', '.join(PROGRAM_BLOCKS)})")
