"""Rebuild the shipped default model and its model card from the shared measured articulation.

Run from the repository root (about a minute)::

    .venv/bin/python -m synthesis.models.build_default \
        ../shared/corpus-samples ../shared/corpus-extra

It fits :class:`CohenMassaro` (default settings) on every recording and token set given,
scores the same settings held out (leave one recording out, leave one speaker out) beside the
hand table and the mean targets, scores CART backing off to it, and writes
``synthesis/data/cohen_massaro_default.json`` (the model, with the scores in its ``info``) and
``synthesis/data/cohen_massaro_default.md`` (the model card, its tables filled from the same
run). A test refits the shipped file from the shared data and compares.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from synthesis.corpora import load_corpus
from synthesis.corpora.synthetic import timed_utterance
from synthesis.evaluation import Evaluation, evaluate
from synthesis.models.acoustic import AcousticArticulator, leave_one_recording_out
from synthesis.models.cart import CartArticulator
from synthesis.models.cohen_massaro import CohenMassaro
from synthesis.models.files import ACOUSTIC_FILE, DEFAULT_FILE, save_model
from synthesis.types import PARAMETERS

DATA_DIR = Path(__file__).resolve().parents[1] / "data"
CARD_FILE = "cohen_massaro_default.md"
CART_TREES: dict[str, Any] = {"min_occurrences": 3, "min_samples_leaf": 3}
"""CART settings under which the shared data grow trees (the defaults grow none there)."""

# Czech-like words with espeak-ng's durations (ms), to state what the model does.
PROBES = {
    "mama": "m 87 a 38 m 87 a 58 sil 7",
    "lupy lípy": "l 81 u 71 p 30 i 64 l 64 iː 161 p 30 i 76 sil 7",
    "tut": "t 80 u 100 t 80",
    "tit": "t 80 i 100 t 80",
    "tat": "t 80 a 100 t 80",
    "afa": "a 100 f 80 a 100",
    "short pause": "a 120 sil 60 a 120",
    "long pause": "a 120 sil 1000 a 120",
}


EDGE_TEXT = "Dobrý den, jak se máte?"


def _scores(ev: Evaluation) -> dict[str, Any]:
    data: dict[str, Any] = ev.to_dict()
    return {
        k: data[k] for k in ("by", "held_out", "folds", "recordings", "scores", "vowel_midpoints")
    }


def _centre_values(model: CohenMassaro, spec: str) -> tuple[tuple[str, ...], np.ndarray]:
    utt = timed_utterance(spec)
    return utt.symbols, model.values_at(utt, np.array([p.centre for p in utt.phones]))


def probes(model: CohenMassaro) -> dict[str, float]:
    """The phonetic figures the card quotes, for ``model``."""
    out: dict[str, float] = {}
    sym, v = _centre_values(model, PROBES["mama"])
    out["closure_mama"] = float(max(v[i, 0] for i, s in enumerate(sym) if s == "m"))
    sym, v = _centre_values(model, PROBES["lupy lípy"])
    out["u_minus_i_protrusion_lupy"] = float(
        v[1, 1] - max(v[i, 1] for i, s in enumerate(sym) if s in ("i", "iː"))
    )
    out["u_protrusion_tut"] = float(_centre_values(model, PROBES["tut"])[1][1, 1])
    out["i_protrusion_tit"] = float(_centre_values(model, PROBES["tit"])[1][1, 1])
    tat = _centre_values(model, PROBES["tat"])[1][1]
    out["a_opening_tat"], out["a_jaw_tat"] = float(tat[0]), float(tat[3])
    out["f_opening_afa"] = float(_centre_values(model, PROBES["afa"])[1][1, 0])
    out["short_pause_opening"] = float(_centre_values(model, PROBES["short pause"])[1][1, 0])
    out["long_pause_opening"] = float(_centre_values(model, PROBES["long pause"])[1][1, 0])
    out["a_opening_before_pause"] = float(_centre_values(model, PROBES["long pause"])[1][0, 0])
    try:  # the end of a real espeak-ng utterance (skipped where the front end is missing)
        from synthesis.pipeline import text_to_utterance

        utt = text_to_utterance(EDGE_TEXT)
        end = model.values_at(utt, np.array([utt.duration]))[0]
        out["utterance_end_opening"], out["utterance_end_jaw"] = float(end[0]), float(end[3])
    except (ImportError, OSError, ValueError):
        pass
    return out


def build(corpora: Sequence[str | Path], data_dir: Path = DATA_DIR) -> dict[str, Any]:
    """Fit, score, write the model and the card; returns the ``info`` block."""
    corpus = load_corpus(list(corpora))
    model = CohenMassaro().fit(corpus.training_items)
    runs = {
        "by_recording": evaluate(corpus, "cohen-massaro", by="recording"),
        "by_speaker": evaluate(corpus, "cohen-massaro", by="speaker"),
        "cart_by_recording": evaluate(corpus, "cart", by="recording"),
        "cart_trees_by_recording": evaluate(corpus, CartArticulator(**CART_TREES), by="recording"),
    }
    acoustic = leave_one_recording_out(corpus)
    runs_acoustic = {"text": acoustic["text"], "audio": acoustic["audio"]}
    table = CohenMassaro.table()
    info: dict[str, Any] = {
        "trained_on": {
            "recordings": [r.name for r in corpus],
            "token_sets": {t.speaker: len(t) for t in corpus.token_sets},
            "speakers": list(corpus.speakers),
            "frames_fitted": model.n_frames_,
            "notes": list(corpus.notes),
        },
        "held_out": {k: _scores(v) for k, v in runs.items()},
        "probes": {"default": probes(model), "table": probes(table)},
        "audio_informed": {
            "held_out": acoustic["held_out"],
            **{k: v.to_dict() for k, v in runs_acoustic.items()},
        },
        "model_card": CARD_FILE,
        "rebuild": "python -m synthesis.models.build_default ../shared/corpus-samples "
        "../shared/corpus-extra",
    }
    data_dir.mkdir(parents=True, exist_ok=True)
    save_model(model, data_dir / DEFAULT_FILE, info)
    # The audio-informed model (cohen-massaro-audio): this default, corrected by the acoustics
    # of every recording with audio; shipped so --speech fits nothing at run time.
    voiced = [r for r in corpus if r.utterance.audio is not None]
    audio_model = AcousticArticulator(model).fit(voiced)
    save_model(
        audio_model,
        data_dir / ACOUSTIC_FILE,
        {
            "trained_on": [r.name for r in voiced],
            "base": DEFAULT_FILE,
            "held_out": info["audio_informed"],
            "model_card": CARD_FILE,
            "rebuild": info["rebuild"],
        },
    )
    text = card(model, runs, info) + acoustic_section(acoustic)
    (data_dir / CARD_FILE).write_text(text, encoding="utf-8")
    return info


FIRST_FIT = {"lip_opening": (0.826, 0.187), "lip_protrusion": (0.655, 0.357)}
"""Leave-one-recording-out (r, RMSE) of the first settings (log α width 1.0, vowel rounding
fitted), from the same command, before the revision the card describes."""


def _first(info: dict[str, Any]) -> str:
    del info
    return "; ".join(f"{p} r {r:.3f}, RMSE {e:.3f}" for p, (r, e) in FIRST_FIT.items())


def _pause_words(d: dict[str, float]) -> str:
    """Whether a short pause goes most of the way to rest or stays with its neighbours."""
    rest, vowel, got = (
        d["long_pause_opening"],
        d["a_opening_before_pause"],
        d["short_pause_opening"],
    )
    share = (vowel - got) / max(vowel - rest, 1e-9)
    way = "most of the way" if share >= 0.5 else "less than half the way"
    return f"a short pause goes {way} to rest ({share:.0%})"


def _leads(model: CohenMassaro) -> str:
    """The fitted leads in words: ``lip_opening +6 ms, ...``."""
    leads = zip(PARAMETERS, model.params_.lead, strict=True)
    return ", ".join(f"{p} {v * 1000:+.0f} ms" for p, v in leads)


def _fmt(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(float(x)) else f"{float(x):.{digits}f}"


def score_table(ev: Evaluation, rows: Sequence[tuple[str, str]]) -> str:
    """A markdown table: one row per (score key, label), r and RMSE per parameter."""
    head = "| model | " + " | ".join(f"{p} r | RMSE" for p in PARAMETERS) + " |"
    rule = "|---|" + "---:|---:|" * len(PARAMETERS)
    lines = [head, rule]
    for key, label in rows:
        s = ev.scores.get(key)
        if s is None:
            continue
        cells = " | ".join(f"{_fmt(s.r[k])} | {_fmt(s.rmse[k])}" for k in range(len(PARAMETERS)))
        lines.append(f"| {label} | {cells} |")
    return "\n".join(lines)


def _token_table(ev: Evaluation, rows: Sequence[tuple[str, str]]) -> str:
    lines = ["| model | " + " | ".join(PARAMETERS) + " |", "|---|" + "---:|" * len(PARAMETERS)]
    for key, label in rows:
        if key in ev.token_r:
            lines.append(f"| {label} | " + " | ".join(_fmt(v) for v in ev.token_r[key]) + " |")
    return "\n".join(lines)


CM_ROWS = (
    ("model", "fitted (this model's settings)"),
    ("cohen-massaro-table", "hand table"),
    ("mean-targets", "mean targets"),
)
CART_ROWS = (("model", "CART"), ("cohen-massaro", "fitted Cohen–Massaro"))


def card(model: CohenMassaro, runs: dict[str, Evaluation], info: dict[str, Any]) -> str:
    """The model card's text (markdown)."""
    d, t = info["probes"]["default"], info["probes"]["table"]
    trained = info["trained_on"]
    rec, spk = runs["by_recording"], runs["by_speaker"]
    pause = model.params_.entry("sil")
    pause_alpha = np.exp(pause[1])
    return f"""# Model card: `cohen-massaro` (the default articulatory model)

The file `{DEFAULT_FILE}` beside this card holds it as JSON numbers (no pickle, nothing that
can run). `talkinghead trajectory`, `say` and `render` use it unless `--model` names another;
`--model cohen-massaro-table` is the hand table it started from. Every figure below comes
from one run of `{info["rebuild"]}`, which also rewrote the model file; a test refits the
model from the same data and compares.

## Data

Measured articulation that no one in this project recorded, all American English:

- Haskins HPRC speaker F01, "The birch canoe slid on the smooth planks.", normal and fast rate
  (EMA, 100 Hz): `F01_B01_S01_R01_N.mat`, `F01_B01_S01_R01_F.mat`;
- Wisconsin XRMB speaker JW11, "sasasa" (pellets, 145.6 Hz): `jw11_tp005.txy`;
- Wisconsin XRMB speaker JW12: 945 stressed-vowel tokens from 51 recordings, measured at the
  vowel's midpoint with the phones on either side (`jw12_vowel_midpoints.csv`).

Recordings: {", ".join(trained["recordings"])}; vowel tokens: {trained["token_sets"]};
{trained["frames_fitted"]} trajectory frames (sampled at 50 Hz) entered the fit. Each speaker's
lips and jaw are normalized on their own (`synthesis/corpora/normalize.py`). JW11 says no
bilabial, so its lip opening has no closure to anchor 0: the fit uses it up to an affine map.
JW12's tokens have no normalized units at all and enter the same way (per-speaker a + b·F).

## Method

Cohen–Massaro coarticulation (`synthesis/models/cohen_massaro.py`) with its parameters as
adjustments of the hand table (`synthesis/models/cm_params.py`), fitted by penalized nonlinear
least squares (`synthesis/models/cm_fit.py`), separately per parameter:

- targets: a shift per phone class and per phone (its Czech equivalent);
- dominance: a shift of log α per class;
- rates: shifts of log θ before and after the centre, per class and overall;
- a lead per parameter: the gestures run that much ahead of the phone labels (articulation
  leads the acoustic boundaries labels mark); the fitted leads are
  {_leads(model)};
- a ridge towards the table on every shift (prior widths: targets 0.2 per class, 0.1 per
  phone; log α 0.3; log θ 0.5; lead 20 ms), one second of speech weighed as 10 observations,
  frame error scale 0.1, each vowel token weighed as one observation;
- **what the speakers share, not what is each one's own.** Every speaker of the data (F01,
  JW11, JW12) gets a deviation of their own from each shift (a random effect, prior width as
  wide as the shared shift's for targets and dominance, three times as wide for rates and
  lead, which speaking rate and style set: F01 read at two rates, JW11 said "sasasa"
  slowly); the model keeps the shared shifts only, so it is fitted for a speaker it has not
  seen. Each speaker's rest is their own too: the shared pause target stays the table's
  (F01 waits before speaking with the jaw half open and the lips apart, JW11 with both
  closed). With one speaker in the data, the fit is that speaker's, rest included;
- diphthongs are glides: each part (a and ʊ of English *now*, o and u of Czech *ou*) takes
  its own target over an equal share of the diphthong's time;
- what does not transfer from English (`NOT_TRANSFERRED` in `synthesis/inventory/czech_map.py`):
  the lip protrusion of Czech vowels keeps the hand table's target, dominance and rates,
  because American English rounds and spreads the lips less than Czech.

These settings were first revised for phonetics, not for scores. The first fit (log α width
1.0, every parameter of every phone free) scored best held out ({_first(info)}), but on the
default head its Czech lost two cues a lipreader needs: the a of "Máma peče" between two
bilabials opened 3.6 mm (the face's test asks at least 4 mm; the table gives 11.3 mm), and
the u of "ušij" was barely narrower than its i (mouth width ratio 0.93; the test asks at most
0.8; table 0.73). Dominance may now move by tens of percent, not by factors, and the vowels'
rounding stays Czech: 5.3 mm and 0.76 on the same head, at the held-out cost below.

English phones reach Czech phones through the explicit map
`synthesis/inventory/czech_map.py` (e.g. ɑː and ʌ are Czech a; ɪ is Czech i); an English phone
with no Czech counterpart (æ, ə, ɹ, w, θ, ð, American ɔ) is fitted as itself, in a class apart
from every Czech phone's, so it never moves a Czech target. Long and short vowels share one
target.

**Pauses**: their dominance and rates are fitted like any phone's, their target is the
table's (each speaker's rest is their own, above): the pause's lip-opening target is
{_fmt(pause[0][0], 2)} (table 0.00) with dominance
α = {_fmt(pause_alpha[0], 2)} (table 0.50). In 60 ms of silence between two a's the lips
reach {_fmt(d["short_pause_opening"], 2)} (table {_fmt(t["short_pause_opening"], 2)}), next to
{_fmt(d["a_opening_before_pause"], 2)} at the a: {_pause_words(d)}. A long pause is held at
the pause target over its interior, so the lips come to rest at
{_fmt(d["long_pause_opening"], 2)} in the middle of 1 s of silence (table
{_fmt(t["long_pause_opening"], 2)}).

## Held-out scores

Pearson r and RMSE (normalized units) per parameter over every measured frame inside the
utterances, each recording predicted by a model fitted without it. (A speaker's normalization
is computed over all of that speaker's recordings, the held-out one included: it uses no
labels, only the range of the sensors.)

Leave one recording out (`talkinghead evaluate ../shared/corpus-samples
../shared/corpus-extra --model cohen-massaro --by recording`; {rec.folds} folds, the 945 vowel
tokens train every fold):

{score_table(rec, CM_ROWS)}

Leave one speaker out (`... --by speaker`; {spk.folds} folds; F01 is predicted from JW11 and
JW12 alone, JW11 from F01 and JW12):

{score_table(spk, CM_ROWS)}

JW12's vowel midpoints, predicted from F01 and JW11 only (r; their units are raw mm, so no
RMSE):

{_token_table(spk, CM_ROWS)}

CART backing off to the fitted model (`--model cart --by recording`). With its default
settings no phone of these three recordings reaches 20 occurrences, so every phone falls back
to the fitted Cohen–Massaro model and CART equals it; with trees grown
({", ".join(f"{k}={v}" for k, v in CART_TREES.items())}):

{score_table(runs["cart_by_recording"], CART_ROWS)}

{
        score_table(
            runs["cart_trees_by_recording"],
            (("model", "CART, trees grown"), ("cohen-massaro", "fitted Cohen–Massaro")),
        )
    }

## What it is not

- **Not Czech.** No Czech articulation was measured; the Czech phones get English speakers'
  gestures through the map, except the vowels' rounding, which is the table's. Even so the
  consonants around them are English-fitted, and contrasts come out smaller than the table's:
  the u–i protrusion contrast at the vowels of "lupy lípy" is
  {_fmt(d["u_minus_i_protrusion_lupy"], 2)} (hand table {_fmt(t["u_minus_i_protrusion_lupy"], 2)});
  u in "tut" reaches protrusion {_fmt(d["u_protrusion_tut"], 2)} (table
  {_fmt(t["u_protrusion_tut"], 2)}), i in "tit" {_fmt(d["i_protrusion_tit"], 2)} (table
  {_fmt(t["i_protrusion_tit"], 2)}). Where textbook Czech lip shapes matter more than fit to
  measured speakers, use `--model cohen-massaro-table`.
- **Not at rest at the edges of an utterance.** espeak-ng ends an utterance a few milliseconds
  after its last phone, and the fitted pause is weaker than the table's, so the trajectory ends
  where the last phone left the lips: at the end of "{EDGE_TEXT}" lip opening
  {_fmt(d.get("utterance_end_opening"), 2)}, jaw {_fmt(d.get("utterance_end_jaw"), 2)} (table
  {_fmt(t.get("utterance_end_opening"), 2)}, {_fmt(t.get("utterance_end_jaw"), 2)}). What is
  played is settled apart from the model: `synthesis.edges` gives every synthesized sentence
  0.15 s of silence at each edge and brings all four parameters to rest (0) at its first and
  last instant, whichever model runs.
- **Not much data.** Three short recordings of two speakers and the vowel table of a third.
  Leaving one speaker out, the model's r beats the table's and the mean targets' on every
  parameter (table above), but by little on lip opening and jaw; its RMSE does not beat the
  table's there (it keeps the table's rest, and F01 rests half open) nor the mean targets' on
  the upper lip raise, and on JW12's vowel midpoints it stays below the table on lip opening
  and jaw. How the speakers'
  deviations and rest are set (random effects, timing three times as wide) was chosen among
  about ten variants scored on these same speaker folds, so those margins are an upper
  estimate. Choosing the ridge's strength per parameter by an inner leave-one-speaker-out
  cross-validation inside the fit was tried first: every inner fold trains on one speaker,
  and for lip opening and jaw it chose the table itself (no fit), in every outer fold. The
  upper lip raise is the weakest parameter.
- What it keeps: bilabial closure (lip opening {_fmt(d["closure_mama"], 2)} at the m of
  "mama"; table {_fmt(t["closure_mama"], 2)}), labiodental contact (f in "afa":
  {_fmt(d["f_opening_afa"], 2)}; table {_fmt(t["f_opening_afa"], 2)}), the open a (lip opening
  {_fmt(d["a_opening_tat"], 2)}, jaw {_fmt(d["a_jaw_tat"], 2)} in "tat"; table
  {_fmt(t["a_opening_tat"], 2)}, {_fmt(t["a_jaw_tat"], 2)}).
- Not a model of the tongue, of emotion or of speaking style; timing is the front end's.
"""


def acoustic_section(result: dict[str, Any]) -> str:
    """The card's section on the audio-informed articulation (synthesis/models/acoustic.py)."""
    head = "| model | " + " | ".join(f"{p} r | RMSE" for p in PARAMETERS) + " |"
    lines = [head, "|---|" + "---:|---:|" * len(PARAMETERS)]
    for key, label in (("text", "text only (fitted Cohen–Massaro)"), ("audio", "audio-informed")):
        s = result[key]
        cells = " | ".join(f"{_fmt(s.r[k])} | {_fmt(s.rmse[k])}" for k in range(len(PARAMETERS)))
        lines.append(f"| {label} | {cells} |")
    table = "\n".join(lines)
    text, audio = result["text"], result["audio"]
    helps = [
        f"{name} (r {text.r[k]:.3f} -> {audio.r[k]:.3f})"
        for k, name in enumerate(PARAMETERS)
        if name in ("lip_opening", "jaw_rotation")
    ]
    return f"""
## Audio-informed articulation (where the voice is known)

`synthesis.models.acoustic.AcousticArticulator` corrects the lip opening and jaw of a text
model by the recording's loudness and coarse spectral shape (six cues, a ridge regression;
the other two parameters stay the text model's); without audio it is the text model. Scored
leave one recording out on the recordings that carry audio
({", ".join(result["held_out"])}): each is predicted by a Cohen–Massaro model fitted on all
the other recordings and vowel tokens, and by the same model corrected with weights fitted
on the other recording with audio, both from the corpus's own phone labels:

{table}

Over the speaker-general text model above the correction moves {" and ".join(helps)}. On the
real talking faces of `../shared/video-samples/`, which it never saw, it helps neither
consistently (`benchmarks/bench_speech_real.py`, the README's figures). So `--speech` plays
the default text model on the voice's aligned phones, and `--model cohen-massaro-audio` (the
file `{ACOUSTIC_FILE}` beside this card: the default corrected by weights fitted on both
recordings) takes the correction. The cues, the ridge (0.1) and the lag (none) were chosen
among four variants scored on the same two folds, with the earlier speaker-fitted text model.
"""


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: the corpora to fit on (default: the shared samples and extras)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("corpus", nargs="+", help="corpus files or directories")
    parser.add_argument("--data-dir", type=Path, default=DATA_DIR, help="where to write")
    args = parser.parse_args(argv)
    info = build(args.corpus, args.data_dir)
    rec = info["held_out"]["by_recording"]["scores"]
    for key in ("model", "cohen-massaro-table"):
        shown = ", ".join(f"{p} r {_fmt(v['r'])}" for p, v in rec[key].items())
        print(f"{key}: {shown}")
    print(f"wrote {args.data_dir / DEFAULT_FILE} and {args.data_dir / CARD_FILE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
