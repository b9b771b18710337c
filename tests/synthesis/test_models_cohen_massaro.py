"""Cohen–Massaro: the formula on a hand-computed case, the hand table's phonetics, pauses.

The fit and the shipped default are tested in ``test_cm_fit.py`` and ``test_cm_default.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from synthesis.corpora.synthetic import timed_utterance
from synthesis.inventory import UnknownPhoneError
from synthesis.models import CohenMassaro, load_model
from synthesis.models.cm_table import resistant_phones, table_entry
from synthesis.types import PARAMETERS, Trajectory, Utterance

OPEN, PROT, RAISE, JAW = range(4)

# Phone durations (ms) as espeak-ng's Czech voice gives them for these words.
WORDS = {
    "mama": "m 87 a 38 m 87 a 58 sil 7",
    "pupa": "sil 49 p 30 u 104 p 30 a 87 sil 7",
    "bobr": "sil 13 b 29 o 75 b 84 r̩ 91 sil 7",
    "lupy lípy": "l 81 u 71 p 30 i 64 l 64 iː 161 p 30 i 76 sil 7",
    "stu": "sil 12 s 69 t 21 u 102 sil 7",
    "sta": "sil 12 s 69 t 21 a 113 sil 7",
}


def at_centres(utt: Utterance, model: CohenMassaro | None = None) -> dict[int, np.ndarray]:
    model = model or CohenMassaro.table()
    centres = np.array([p.centre for p in utt.phones])
    values = model.values_at(utt, centres)
    return {i: values[i] for i in range(len(utt.phones))}


def test_two_phone_case_matches_the_formula_by_hand() -> None:
    utt = timed_utterance("a 200 m 100")  # centres 0.10 and 0.25
    a, m = table_entry("a"), table_entry("m")
    t = 0.15  # after a's centre, before m's
    for k in range(4):
        d_a = a.alpha[k] * math.exp(-abs(t - 0.10) / a.spread_after[k])
        d_m = m.alpha[k] * math.exp(-abs(t - 0.25) / m.spread_before[k])
        expected = (d_a * a.target[k] + d_m * m.target[k]) / (d_a + d_m)
        assert CohenMassaro.table().values_at(utt, np.array([t]))[0, k] == pytest.approx(
            expected, rel=1e-12
        )


def test_exponent_c_enters_as_a_power_of_the_distance() -> None:
    utt = timed_utterance("a 200 m 100")
    a, m = table_entry("a"), table_entry("m")
    t, c = 0.05, 2.0  # before a's centre: a uses its spread_before
    model = CohenMassaro.table()
    model.exponent = c
    got = model.values_at(utt, np.array([t]))[0, OPEN]
    d_a = a.alpha[0] * math.exp(-((0.05 / a.spread_before[0]) ** c))
    d_m = m.alpha[0] * math.exp(-((0.20 / m.spread_before[0]) ** c))
    assert got == pytest.approx((d_a * a.target[0] + d_m * m.target[0]) / (d_a + d_m), rel=1e-9)


@pytest.mark.parametrize("word", ["mama", "pupa", "bobr"])
def test_bilabials_close_the_lips(word: str) -> None:
    utt = timed_utterance(WORDS[word])
    values = at_centres(utt)
    bilabial = [i for i, p in enumerate(utt.phones) if p.symbol in ("p", "b", "m")]
    assert len(bilabial) == 2
    for i in bilabial:
        assert values[i][OPEN] <= 0.1, (word, utt.phones[i], values[i])
    vowels = [i for i, p in enumerate(utt.phones) if p.symbol in ("a", "u", "o")]
    assert max(values[i][OPEN] for i in vowels) > 0.1  # the lips do open in between


def test_u_is_more_protruded_than_i_in_lupy_lipy() -> None:
    utt = timed_utterance(WORDS["lupy lípy"])
    v = at_centres(utt)
    u = v[1][PROT]
    for i, p in enumerate(utt.phones):
        if p.symbol in ("i", "iː"):
            assert u > v[i][PROT] + 0.5, (p, v[i])


def test_anticipatory_rounding_before_u() -> None:
    stu, sta = timed_utterance(WORDS["stu"]), timed_utterance(WORDS["sta"])
    v_stu, v_sta = at_centres(stu), at_centres(sta)
    for i in (1, 2):  # s and t, before the vowel
        assert v_stu[i][PROT] > v_sta[i][PROT] + 0.2
    # and the protrusion rises through the consonants towards u
    assert v_stu[1][PROT] < v_stu[2][PROT] < v_stu[3][PROT]


@pytest.mark.parametrize("symbol", ["f", "v"])
def test_labiodental_contact(symbol: str) -> None:
    v = at_centres(timed_utterance(f"a 100 {symbol} 80 a 100"))
    assert v[1][OPEN] <= 0.2 and v[1][RAISE] >= 0.35
    assert v[0][OPEN] > 0.6


@pytest.mark.parametrize("symbol", ["u", "uː", "o", "ʃ", "ʒ", "t͡ʃ"])
def test_strong_protrusion(symbol: str) -> None:
    v = at_centres(timed_utterance(f"a 100 {symbol} 100 a 100"))
    assert v[1][PROT] >= 0.5, v[1]


@pytest.mark.parametrize("symbol", ["i", "iː"])
def test_spread_lips(symbol: str) -> None:
    v = at_centres(timed_utterance(f"t 80 {symbol} 100 t 80"))
    assert v[1][PROT] <= -0.5, v[1]


@pytest.mark.parametrize("symbol", ["a", "aː"])
def test_open_jaw(symbol: str) -> None:
    v = at_centres(timed_utterance(f"t 80 {symbol} 100 t 80"))
    assert v[1][JAW] >= 0.6 and v[1][OPEN] >= 0.6, v[1]


@pytest.mark.parametrize("symbol", ["k", "ɡ", "h", "j"])
def test_low_dominance_phones_take_their_neighbours_shape(symbol: str) -> None:
    for vowel in ("a", "u"):
        v = at_centres(timed_utterance(f"{vowel} 100 {symbol} 60 {vowel} 100"))
        vowel_target = np.asarray(table_entry(vowel).target)
        own = np.asarray(table_entry(symbol).target)
        # closer to the vowel's lips than to its own target, in opening and protrusion
        for k in (OPEN, PROT):
            assert (
                abs(v[1][k] - vowel_target[k]) < abs(v[1][k] - own[k])
                or abs(vowel_target[k] - own[k]) < 0.05
            )


def test_resistant_phones_resist_their_neighbours() -> None:
    assert {"p", "b", "m", "f", "v"} <= resistant_phones("lip_opening")
    assert {"u", "uː", "o", "ʃ", "ʒ", "t͡ʃ", "i", "iː"} <= resistant_phones("lip_protrusion")
    assert {"a", "aː", "s", "z"} <= resistant_phones("jaw_rotation")
    assert not {"k", "ɡ", "ɦ", "j"} & set().union(*(resistant_phones(p) for p in PARAMETERS))
    # ʃ keeps rounded lips between spread vowels, far from their spreading
    v = at_centres(timed_utterance("i 100 ʃ 90 i 100"))
    assert v[1][PROT] > 0.2 and v[1][PROT] - max(v[0][PROT], v[2][PROT]) > 0.6


def test_long_pause_is_held_at_rest_and_the_trajectory_stays_smooth() -> None:
    utt = timed_utterance("a 100 sil 2000 u 100")
    model = CohenMassaro.table()
    pause = table_entry("sil").target
    middle = model.values_at(utt, np.array([1.1]))
    np.testing.assert_allclose(middle[0], pause, atol=1e-3)
    # held over the interior; only u's long anticipatory rounding reaches in before speech
    interior = model.values_at(utt, np.linspace(0.3, 1.5, 50))
    np.testing.assert_allclose(interior, np.tile(pause, (50, 1)), atol=0.02)
    traj = model.trajectory(utt, fps=200)
    assert np.max(np.abs(np.diff(traj.values, axis=0))) < 0.1  # no jump between frames


def test_trajectory_frames_cover_the_utterance() -> None:
    utt = timed_utterance(WORDS["mama"])  # 0.277 s
    for fps in (25.0, 100.0, 7.5):
        traj = CohenMassaro.table().trajectory(utt, fps=fps)
        n = math.ceil(utt.duration * fps) + 1
        assert isinstance(traj, Trajectory) and traj.names == PARAMETERS
        np.testing.assert_allclose(traj.times, np.arange(n) / fps)
        assert traj.times[-1] >= utt.duration
    with pytest.raises(ValueError, match="fps"):
        CohenMassaro.table().trajectory(utt, fps=0)


def test_unknown_phone_is_named() -> None:
    utt = timed_utterance("a 100 m 50")
    bad = Utterance(utt.text, "cs", (*utt.phones[:1], type(utt.phones[1])("ʘ", 0.1, 0.15)))
    with pytest.raises(UnknownPhoneError, match="ʘ"):
        CohenMassaro.table().trajectory(bad)


def test_unfitted_model_refuses_and_names_give_the_table_and_the_default() -> None:
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        CohenMassaro().trajectory(timed_utterance("a 100"))
    assert isinstance(load_model(None), CohenMassaro)
    table = load_model("cohen-massaro-table")
    assert isinstance(table, CohenMassaro) and not table.params_.mapped
    utt = timed_utterance(WORDS["pupa"])
    np.testing.assert_array_equal(
        table.trajectory(utt).values, CohenMassaro.table().trajectory(utt).values
    )
    # the default is not the table: it is the fitted model shipped as data
    assert not np.allclose(
        load_model("cohen-massaro").trajectory(utt).values, table.trajectory(utt).values
    )


@pytest.mark.parametrize("name", ["cohen-massaro-table", "cohen-massaro"])
@pytest.mark.parametrize("word", ["mama", "pupa", "bobr"])
def test_bilabials_close_with_real_espeak_timing(word: str, name: str) -> None:
    from synthesis.frontend import available_backends
    from synthesis.pipeline import text_to_utterance

    if "espeak" not in available_backends():
        pytest.skip("espeak-ng front end not available")
    utt = text_to_utterance(word)  # the real espeak-ng synthesis and its phone events
    model = load_model(name)
    assert isinstance(model, CohenMassaro)
    values = at_centres(utt, model)
    bilabial = [i for i, p in enumerate(utt.phones) if p.symbol in ("p", "b", "m")]
    assert len(bilabial) == 2, utt.symbols
    assert all(values[i][OPEN] <= 0.1 for i in bilabial)


def test_load_model_errors_name_the_spec(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="'nonsense'.*cohen-massaro, cohen-massaro-table"):
        load_model("nonsense")
    with pytest.raises(ValueError, match="talkinghead train"):
        load_model("cart")  # a kind that needs training first
    garbage = tmp_path / "garbage.json"
    garbage.write_bytes(b"\x00\x01 not a model")
    with pytest.raises(ValueError, match="garbage.json is neither a talkinghead JSON model"):
        load_model(str(garbage))
    foreign = tmp_path / "foreign.json"
    foreign.write_text('{"not": "a model"}')
    with pytest.raises(ValueError, match="foreign.json is not a talkinghead model file"):
        load_model(str(foreign))
