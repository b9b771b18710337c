"""Writing an alignment: a Praat TextGrid with ``phones`` and ``words`` tiers, or a label file.

The TextGrid's ``phones`` tier is what every loader of the project reads
(:func:`synthesis.textgrid.read_phones_textgrid`); the ``words`` tier carries the words in
the order of the text, pauses between them left as empty intervals. A ``.lab`` file has only
the phones (``start end phone`` lines).
"""

from __future__ import annotations

from pathlib import Path

from praatio import textgrid as tgio
from praatio.data_classes.interval_tier import IntervalTier

from synthesis.align.aligner import AlignError, Alignment
from synthesis.frontend.labels import write_label_file

SUFFIXES = (".textgrid", ".lab")


def write_alignment(alignment: Alignment, path: str | Path) -> Path:
    """Write ``alignment`` to ``path`` (``.TextGrid``: phones and words; ``.lab``: phones)."""
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in SUFFIXES:
        raise AlignError(f"--out {out}: use a .TextGrid or a .lab file name")
    if suffix == ".lab":
        write_label_file(alignment.phones, out)
        return out
    end = alignment.duration
    grid = tgio.Textgrid(minTimestamp=0.0, maxTimestamp=end)
    grid.addTier(
        IntervalTier("phones", [(p.start, p.end, p.symbol) for p in alignment.phones], 0.0, end)
    )
    words = [(w.start, w.end, w.text) for w in alignment.words if w.end > w.start]
    grid.addTier(IntervalTier("words", words, 0.0, end))
    grid.save(str(out), format="long_textgrid", includeBlankSpaces=True)
    return out


def read_words(path: str | Path) -> list[tuple[str, float, float]]:
    """The non-empty intervals of a TextGrid's ``words`` tier as (word, start, end)."""
    grid = tgio.openTextgrid(str(path), includeEmptyIntervals=False)
    if "words" not in grid.tierNames:
        raise ValueError(f"TextGrid {path} has no 'words' tier")
    tier = grid.getTier("words")
    return [(e.label, float(e.start), float(e.end)) for e in tier.entries if e.label.strip()]
