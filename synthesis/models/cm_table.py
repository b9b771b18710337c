"""Target and dominance table of the default Cohen–Massaro model (a data module).

For each phone s and parameter p (order :data:`synthesis.types.PARAMETERS`: lip opening, lip
protrusion, upper lip raise, jaw rotation) the table gives

- ``target`` T_sp in the normalized units of :mod:`synthesis.types`;
- ``alpha`` α_sp in (0, 1], the dominance magnitude;
- ``spread_before`` / ``spread_after``: the time constants (seconds) of the dominance before
  and after the segment centre, so that θ = spread^-c in D(τ) = α·exp(-θ·|τ|^c).

The values are built from phonetic classes (:data:`CATEGORIES`, first match wins) with
per-phone overrides (:data:`OVERRIDES`); vowels come from height, backness and rounding
(:func:`vowel_entry`), diphthongs average the targets of their parts. The reasoning:

- **Bilabial closure** (p b m): lip opening 0 with α = 1 and a short spread, so the closure is
  reached at the centre and does not leak far into neighbours (Löfqvist & Gracco 1997: bilabial
  closure is obligatory, lip aperture is their controlled variable). Protrusion α is low: the
  lips round with their neighbours during a closure ("bu" vs "bi").
- **Labiodental contact** (f v): the lower lip touches the upper teeth, so the opening is small
  (0.1) and the upper lip is raised to bare the teeth (0.5), both with α = 1.
- **Protrusion**: rounded vowels u uː (0.9), o oː (0.7) and the post-alveolars ʃ ʒ t͡ʃ d͡ʒ
  (0.8; English and Czech post-alveolars are produced with protruded lips, Ladefoged &
  Maddieson 1996 §5.2) have α = 1 and a long spread before the centre: anticipatory lip
  rounding begins several segments ahead (Benguerel & Cowan 1974; Cohen & Massaro 1993 use
  exactly this asymmetry for protrusion).
- **Spread lips** for front high vowels i iː (protrusion -0.8, α = 0.9).
- **Open jaw** for a aː (jaw 0.85, opening 0.9, jaw α = 0.9); sibilants s z t͡s keep the jaw
  high (0.1) with α = 1: a sibilant needs a narrow teeth gap (Lindblom 1983 on jaw in
  sibilants).
- **Low dominance** for phones that take the shape of their neighbours: velars k ɡ x ŋ and j
  (α 0.01 for the lips, 0.03 for the jaw), glottals ɦ ʔ (0.005, 0.01): their lips are free, so
  at their centre the neighbouring vowels' dominance, though decayed, outweighs their own
  (Cohen & Massaro 1993: low-dominance consonants "assimilate" the vowel).
- **Pause**: lips lightly closed, jaw nearly closed, neutral protrusion, with moderate α
  (0.5) and a short spread (30 ms), so a pause does not close the lips of the phones before
  it; a long pause is held at rest over its interior (:data:`synthesis.models.base.PAUSE_HOLD`).
- **Vowels** have a lower opening α (0.3) than the bilabials (1.0), so a closure between two
  open vowels still reaches lip opening below 0.1 at its centre at espeak's Czech rate
  (vowels 40–100 ms).

Phones with α >= :data:`RESISTANT_ALPHA` in a parameter are that parameter's "articulatory
resistant" phones (paper §5.1), used by the CART questions.

References: M. M. Cohen and D. W. Massaro, "Modeling coarticulation in synthetic visual
speech", Models and Techniques in Computer Animation, 1993; A. Löfqvist and V. Gracco, JASA
102(3), 1997; A. P. Benguerel and H. A. Cowan, Phonetica 30, 1974; P. Ladefoged and I.
Maddieson, The Sounds of the World's Languages, 1996.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cache

from synthesis import inventory
from synthesis.inventory import PhoneInfo
from synthesis.types import PARAMETERS

Quad = tuple[float, float, float, float]

EXPONENT_C: float = 1.0
"""The exponent c of the dominance function (Cohen & Massaro 1993 use c = 1)."""

RESISTANT_ALPHA: float = 0.9
"""α at or above which a phone is articulatory resistant for a parameter."""


@dataclass(frozen=True)
class Entry:
    """Targets and dominance of one phone, one value per parameter."""

    target: Quad
    alpha: Quad
    spread_before: Quad
    spread_after: Quad

    def __post_init__(self) -> None:
        for name in ("target", "alpha", "spread_before", "spread_after"):
            if len(getattr(self, name)) != len(PARAMETERS):
                raise ValueError(f"Entry.{name} needs {len(PARAMETERS)} values")
        if not all(0.0 < a <= 1.0 for a in self.alpha):
            raise ValueError(f"alpha must lie in (0, 1], got {self.alpha}")
        if not all(s > 0 for s in self.spread_before + self.spread_after):
            raise ValueError("spreads must be positive seconds")


def _same(v: float) -> Quad:
    return (v, v, v, v)


def entry(target: Quad, alpha: Quad, spread: Quad, spread_before: Quad | None = None) -> Entry:
    """An :class:`Entry` whose spread is ``spread`` after the centre and ``spread_before``
    (default the same) before it."""
    return Entry(target, alpha, spread_before or spread, spread)


# Consonant categories, first match wins: (name, test, entry).
CATEGORIES: tuple[tuple[str, Callable[[PhoneInfo], bool], Entry], ...] = (
    (
        "pause",
        lambda i: i.has("pause"),
        entry((0.0, 0.0, 0.05, 0.05), (0.5, 0.5, 0.5, 0.5), _same(0.03)),
    ),
    (
        "bilabial stop (p b m)",
        lambda i: i.has("bilabial_stop"),
        entry((0.0, 0.0, 0.0, 0.2), (1.0, 0.15, 0.8, 0.5), (0.02, 0.04, 0.025, 0.04)),
    ),
    (
        "labiodental (f v)",
        lambda i: i.has("labiodental"),
        entry((0.1, -0.1, 0.5, 0.15), (1.0, 0.3, 1.0, 0.6), (0.025, 0.04, 0.025, 0.04)),
    ),
    (
        "post-alveolar (ʃ ʒ t͡ʃ d͡ʒ)",
        lambda i: i.has("post_alveolar"),
        entry(
            (0.25, 0.8, 0.4, 0.15),
            (0.7, 1.0, 0.7, 0.8),
            (0.035, 0.06, 0.035, 0.035),
            spread_before=(0.035, 0.08, 0.035, 0.035),
        ),
    ),
    (
        "alveolar sibilant (s z t͡s)",
        lambda i: i.has("sibilant"),
        entry((0.2, -0.2, 0.2, 0.1), (0.6, 0.3, 0.4, 1.0), (0.035, 0.05, 0.035, 0.035)),
    ),
    (
        "labial-velar (w)",
        lambda i: i.has("labial") and i.has("rounded"),
        entry(
            (0.15, 0.9, 0.2, 0.2),
            (0.8, 1.0, 0.5, 0.4),
            (0.03, 0.06, 0.03, 0.04),
            spread_before=(0.03, 0.08, 0.03, 0.04),
        ),
    ),
    (
        "rhotic approximant (ɹ)",
        lambda i: i.has("rhotic") and i.has("consonant"),
        entry((0.3, 0.4, 0.25, 0.25), (0.5, 0.6, 0.3, 0.4), (0.035, 0.05, 0.035, 0.04)),
    ),
    (
        "dental (θ ð)",
        lambda i: i.has("dental"),
        entry((0.3, -0.1, 0.2, 0.25), (0.7, 0.3, 0.4, 0.7), (0.03, 0.04, 0.03, 0.035)),
    ),
    (
        "trill (r r̝)",
        lambda i: i.has("trill"),
        entry((0.3, 0.0, 0.15, 0.3), (0.4, 0.2, 0.3, 0.5), (0.035, 0.04, 0.035, 0.035)),
    ),
    (
        "palatal (c ɟ ɲ j)",
        lambda i: i.has("palatal"),
        entry((0.25, -0.3, 0.15, 0.2), (0.3, 0.3, 0.2, 0.5), (0.035, 0.04, 0.035, 0.035)),
    ),
    (
        "velar (k ɡ x ŋ)",
        lambda i: i.has("velar"),
        entry((0.35, 0.0, 0.15, 0.3), (0.01, 0.01, 0.01, 0.03), (0.04, 0.04, 0.04, 0.04)),
    ),
    (
        "glottal (ɦ ʔ)",
        lambda i: i.has("glottal"),
        entry((0.4, 0.0, 0.15, 0.35), (0.005, 0.005, 0.005, 0.01), (0.04, 0.04, 0.04, 0.04)),
    ),
    (
        "other consonant (t d n l ...)",
        lambda i: i.has("consonant"),
        entry((0.3, 0.0, 0.15, 0.25), (0.35, 0.2, 0.3, 0.5), (0.035, 0.04, 0.035, 0.035)),
    ),
)
"""Class-based defaults for consonants and the pause."""

OVERRIDES: dict[str, dict[str, Quad]] = {
    # ř is produced with a higher jaw than r and slight lip rounding (Šimáčková et al. 2012).
    "r̝": {"target": (0.25, 0.2, 0.2, 0.2), "alpha": (0.5, 0.4, 0.3, 0.7)},
    "r̝̊": {"target": (0.25, 0.2, 0.2, 0.2), "alpha": (0.5, 0.4, 0.3, 0.7)},
    # j takes its neighbours' lip shape (the issue names it with k g h).
    "j": {"alpha": (0.01, 0.01, 0.01, 0.03)},
    # a and aː: the most open Czech vowels.
    "a": {"target": (0.9, -0.1, 0.3, 0.85)},
    "aː": {"target": (0.9, -0.1, 0.3, 0.85)},
}
"""Per-phone replacements of whole fields of the class-based entry."""


def vowel_entry(info: PhoneInfo) -> Entry:
    """The entry of a monophthong from its height, backness and rounding."""
    rounded, front = info.has("rounded"), info.has("front")
    height = "high" if info.has("high") else "low" if info.has("low") else "mid"
    opening = {"high": 0.3, "mid": 0.55, "low": 0.85}[height] - (0.15 if rounded else 0.0)
    jaw = {"high": 0.15, "mid": 0.45, "low": 0.8}[height]
    if rounded:
        protrusion = {"high": 0.9, "mid": 0.7, "low": 0.45}[height]
    elif front:
        protrusion = {"high": -0.8, "mid": -0.45, "low": -0.2}[height]
    else:
        protrusion = -0.1 if height == "low" else 0.0
    raise_ = (
        0.35 if (front and height == "high" and not rounded) else 0.3 if height == "low" else 0.2
    )
    spread_high_front = front and height == "high" and not rounded
    alpha_prot = 1.0 if rounded and height != "low" else 0.9 if spread_high_front else 0.5
    alpha_jaw = 0.9 if height == "low" else 0.6
    if rounded:
        prot_before, prot_after = 0.12, 0.08
    elif spread_high_front:
        prot_before, prot_after = 0.08, 0.06
    else:
        prot_before, prot_after = 0.04, 0.04
    return Entry(
        target=(opening, protrusion, raise_, jaw),
        alpha=(0.3, alpha_prot, 0.4, alpha_jaw),
        spread_before=(0.032, prot_before, 0.035, 0.035),
        spread_after=(0.032, prot_after, 0.035, 0.035),
    )


def _category_entry(info: PhoneInfo) -> Entry:
    for _name, test, value in CATEGORIES:
        if test(info):
            return value
    raise LookupError(f"no Cohen–Massaro category for {info.symbol!r}")  # pragma: no cover


@cache
def table_entry(symbol: str) -> Entry:
    """The table entry of ``symbol`` (any spelling the inventory accepts).

    Raises :class:`synthesis.inventory.UnknownPhoneError` naming an unknown phone.
    """
    info = inventory.get(symbol)
    if info.has("vowel"):
        if info.components:
            parts = [vowel_entry(inventory.get(c)) for c in info.components]
            mean = tuple(sum(p.target[k] for p in parts) / len(parts) for k in range(4))
            value = replace(parts[0], target=mean)  # type: ignore[arg-type]
        else:
            value = vowel_entry(info)
    else:
        value = _category_entry(info)
    override = OVERRIDES.get(info.symbol)
    return replace(value, **override) if override else value


def resistant_phones(parameter: str) -> frozenset[str]:
    """The articulatory-resistant phones of ``parameter``: α >= :data:`RESISTANT_ALPHA`."""
    k = PARAMETERS.index(parameter)
    return frozenset(s for s in inventory.symbols() if table_entry(s).alpha[k] >= RESISTANT_ALPHA)


@cache
def phone_class(symbol: str) -> str:
    """The table class of ``symbol``: the consonant category name of :data:`CATEGORIES`
    (``"bilabial stop (p b m)"``, ``"pause"``), or for a vowel its height, backness and
    rounding (``"vowel high front"``, ``"vowel mid back rounded"``; a diphthong takes its first
    part's). Phones of one class share their fitted class-level adjustments."""
    info = inventory.get(symbol)
    if info.has("vowel"):
        nucleus = inventory.get(info.components[0]) if info.components else info
        height = "high" if nucleus.has("high") else "low" if nucleus.has("low") else "mid"
        side = "front" if nucleus.has("front") else "back"
        return f"vowel {height} {side}" + (" rounded" if nucleus.has("rounded") else "")
    for name, test, _value in CATEGORIES:
        if test(info):
            return name
    raise LookupError(f"no Cohen–Massaro category for {info.symbol!r}")  # pragma: no cover
