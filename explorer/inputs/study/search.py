"""Section ``[search]``: the closed-loop search of the confirmation (:mod:`explorer.analysis.search`).

    [search]
    enabled = true          # false: the full model confirms the top_k distinct designs once
    budget = 10000          # full-model simulations the search may spend (tuning, tests, bands)
    round_size = 6          # distinct designs confirmed per round
    max_rounds = 20         # rounds at most (the budget usually ends the search first)
    seed = 0                # the surrogate's seed (the trees'; the Gaussian process is seedless)
    surrogate = "gp"        # "gp": Gaussian processes; "trees": extremely randomised trees

The search confirms designs in rounds, fits a model of the full model's outcomes after each
round and picks the next round by the predicted probability of meeting every requirement
times the yield; it stops when ``[ranking] top_k`` designs pass every requirement on every
repeat, at nominal and at the worst case of the ``[unknowns]`` band, or when ``budget`` is spent.

Why these defaults: on the paper study one design costs at most about 400 runs with
``[tuning] mode = "auto"`` (a tuning of at most 300 step runs, the 6 tests, 16 band samples
of the 6 tests), a short run about 20 ms; 10000 runs are then about 100 s on 2 cores, some 25
designs in about four rounds of 6 (2 cores: 3 tunings each per round).
"""

from __future__ import annotations

from dataclasses import dataclass

from explorer.core.errors import StudyError
from explorer.inputs.study._section import Section, check_table

__all__ = ["Search", "parse_search", "SURROGATES", "SECTION"]

#: the surrogate models of the full model's outcomes (explorer.analysis.search.surrogate)
SURROGATES = ("gp", "trees")

_KEYS = ("enabled", "budget", "round_size", "max_rounds", "seed", "surrogate")


@dataclass(frozen=True)
class Search:
    """Section ``[search]`` (see the module docstring for the defaults' reasons)."""

    enabled: bool = True
    budget: int = 10000
    round_size: int = 6
    max_rounds: int = 20
    seed: int = 0
    surrogate: str = "gp"


def _whole(v, here: str, lo: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or v < lo:
        raise StudyError(f"{here}: {v!r} must be a whole number >= {lo}")
    return v


def parse_search(table, where: str) -> Search:
    table = check_table(where, "search", table, _KEYS)
    kw: dict = {}
    for key, value in table.items():
        here = f"{where} [search].{key}"
        if key == "enabled":
            if not isinstance(value, bool):
                raise StudyError(f"{here}: {value!r} must be true or false")
            kw[key] = value
        elif key == "surrogate":
            if value not in SURROGATES:
                raise StudyError(
                    f"{here}: {value!r} is not allowed; choose one of " + ", ".join(map(repr, SURROGATES))
                )
            kw[key] = value
        else:
            kw[key] = _whole(value, here, 0 if key == "seed" else 1)
    return Search(**kw)


def _dump(s: Search) -> dict:
    return {k: getattr(s, k) for k in _KEYS}


def _schema() -> dict:
    whole = lambda lo, default, what: {  # noqa: E731
        "type": "integer",
        "minimum": lo,
        "default": default,
        "description": what,
    }
    d = Search()
    return {
        "type": "object",
        "title": "[search]",
        "additionalProperties": False,
        "description": "the closed-loop search of the confirmation (explorer.analysis.search)",
        "properties": {
            "enabled": {
                "type": "boolean",
                "default": d.enabled,
                "description": "false: the top_k distinct designs are confirmed once, no search",
            },
            "budget": whole(1, d.budget, "full-model simulations the search may spend"),
            "round_size": whole(1, d.round_size, "distinct designs confirmed per round"),
            "max_rounds": whole(1, d.max_rounds, "rounds at most"),
            "seed": whole(0, d.seed, "seed of the surrogate"),
            "surrogate": {
                "enum": list(SURROGATES),
                "default": d.surrogate,
                "description": "gp: Gaussian processes; trees: extremely randomised trees",
            },
        },
    }


SECTION = Section("search", lambda t, ctx: parse_search(t, ctx.where), Search, _dump, _schema)
