"""Speed of the virtual head: deformation, offscreen rendering, MP4 export.

Run: .venv/bin/python benchmarks/bench_face.py [--quick]

Figures (last line, JSON):
- ``head_build_s``, ``animator_init_s``: one-off costs (the MakeHuman head from its asset;
  zones and the linear map);
- ``deform_fps``: ``Animator.deform`` calls per second for the default head (all meshes),
  the best of five rounds;
- ``render_fps_in_place`` / ``render_fps_rebuild`` at 640x480 with 4x multisampling:
  vertex buffers rewritten in place vs the mesh nodes rebuilt each frame (the baseline),
  and ``render_speedup_in_place`` their ratio; the same without multisampling (``_no_msaa``,
  what videos and the live twin use) and at 64x48, where pixel work is small and the
  per-frame geometry path (normals, upload or rebuild) is most of the frame;
- ``render_fps_no_msaa_pbr`` and ``render_speedup_vertex_shading``: pyrender's per-fragment
  shader, the baseline of the default per-vertex shading, in the same run;
- ``frame_ms``: where a 640x480 frame's time goes without multisampling (deform, normals,
  upload, raster, readback; ms per frame) and ``mp4_stage_s``: the same for the 10 s MP4,
  with ``label`` and ``encode`` (the writer thread, overlapping the renderer) and ``wall``;
- ``mp4_10s_wall_s`` and ``mp4_realtime_factor`` (wall time / 10 s): a 10 s 640x480 H.264
  MP4 with audio muxed, as ``talkinghead render --out OUT.mp4`` writes it;
- ``mouth_width_u_mm``, ``mouth_width_i_mm`` and their ratio: the mouth's width at the
  centres of u and i in "Dobrý den, ušij mi modrou košili." (the acceptance asks <= 0.8).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from envelope import emit

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from face import Animator, FaceModel
from synthesis.types import PARAMETERS, Trajectory


def _params(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 1, size=(n, 4))
    p[:, 1] = rng.uniform(-1, 1, size=n)
    return p


def _render_fps(
    head: FaceModel,
    anim: Animator,
    frames: int,
    size: tuple[int, int] = (640, 480),
    stages: dict[str, float] | None = None,
    **kwargs: Any,
) -> float:
    """Frames per second of ``Renderer.render`` for random parameters (first frame excluded).

    With ``stages``, the renderer's per-stage milliseconds per frame are stored there.
    """
    from face.render import STAGES, Renderer

    params = _params(frames + 1, seed=1)
    with Renderer(head, size[0], size[1], animator=anim, **kwargs) as r:
        r.render(params[0])  # context, shaders and first upload are not per-frame costs
        r.timings = dict.fromkeys(STAGES, 0.0)
        t = time.perf_counter()
        for p in params[1:]:
            r.render(p)
        fps = frames / (time.perf_counter() - t)
        if stages is not None:
            stages.update({k: round(1000 * v / frames, 2) for k, v in r.timings.items()})
        return fps


def _mouth_widths() -> dict[str, float]:
    """The mouth's width (mm) at the centres of u and i of a sentence, through the pipeline."""
    from face import lips, load_default_face
    from synthesis.models import load_model
    from synthesis.pipeline import text_to_utterance

    head = load_default_face()
    anim = Animator(head)
    utt = text_to_utterance("Dobrý den, ušij mi modrou košili.")
    traj = load_model(None).trajectory(utt, fps=100.0)
    out = {}
    for phone in utt.phones:
        s = phone.symbol.strip("ˈˌː")
        if s in ("u", "i") and s not in out:
            p = anim.params_from_trajectory(traj, [phone.centre])[0]
            out[s] = 1000 * lips.mouth_width(head, anim.deform(p))
    return out


def main() -> None:
    quick = "--quick" in sys.argv
    from face.default_head import load_default_face
    from face.video import write_video, write_wav

    t = time.perf_counter()
    head = load_default_face()
    build_s = time.perf_counter() - t
    t = time.perf_counter()
    anim = Animator(head)
    init_s = time.perf_counter() - t

    # Best of five rounds of 1000 calls: the shared machine's other load only slows a round
    # down, so the fastest is the closest to the deform's own cost (as timeit advises).
    params = _params(1000)
    deform_fps = 0.0
    for _ in range(5):
        t = time.perf_counter()
        for p in params:
            anim.deform(p)
        deform_fps = max(deform_fps, len(params) / (time.perf_counter() - t))

    n = 8 if quick else 15
    tiny = (64, 48)  # little pixel work: the per-frame geometry path is most of the frame
    cases: dict[str, dict[str, Any]] = {
        "in_place": {},
        "rebuild": {"in_place": False},
        "no_msaa": {"samples": 0},
        "no_msaa_rebuild": {"samples": 0, "in_place": False},
        "no_msaa_pbr": {"samples": 0, "shading": "pbr"},
        "tiny": {"samples": 0, "size": tiny},
        "tiny_rebuild": {"samples": 0, "in_place": False, "size": tiny},
    }
    # Each case twice, interleaved, best of two: other load on the machine hits both alike.
    fps = {k: 0.0 for k in cases}
    stages: dict[str, float] = {}
    for _ in range(2):
        for k, kw in cases.items():
            frames = 3 * n if "tiny" in k else 2 * n if k == "no_msaa" else n
            got = {} if k == "no_msaa" else None
            value = _render_fps(head, anim, frames, stages=got, **kw)
            if value > fps[k]:
                fps[k] = value
                if got is not None:
                    stages = got

    seconds = 2.0 if quick else 10.0
    times = np.arange(0.0, seconds + 1e-9, 0.01)
    wave = 0.5 + 0.5 * np.sin(2 * np.pi * 4 * times)
    traj = Trajectory(
        times, np.stack([wave, 0.4 * np.sin(times), 0 * times, 0.7 * wave], 1), PARAMETERS
    )
    with tempfile.TemporaryDirectory() as tmp:
        rate = 22050
        audio = write_wav(
            Path(tmp) / "a.wav",
            0.1 * np.sin(2 * np.pi * 200 * np.arange(int(seconds * rate)) / rate),
            rate,
        )
        t = time.perf_counter()
        info = write_video(Path(tmp) / "v.mp4", [traj], audio, head=head)
        mp4_s = time.perf_counter() - t
    widths = _mouth_widths()

    figures = {
        "skin_vertices": head.meshes["skin"].n_vertices,
        "all_vertices": sum(m.n_vertices for m in head.meshes.values()),
        "head_build_s": round(build_s, 3),
        "animator_init_s": round(init_s, 3),
        "deform_fps": round(deform_fps, 1),
        "render_fps_in_place": round(fps["in_place"], 2),
        "render_fps_rebuild": round(fps["rebuild"], 2),
        "render_speedup_in_place": round(fps["in_place"] / fps["rebuild"], 3),
        "render_fps_no_msaa": round(fps["no_msaa"], 2),
        "render_fps_no_msaa_rebuild": round(fps["no_msaa_rebuild"], 2),
        "render_speedup_in_place_no_msaa": round(fps["no_msaa"] / fps["no_msaa_rebuild"], 3),
        "render_fps_no_msaa_pbr": round(fps["no_msaa_pbr"], 2),
        "render_speedup_vertex_shading": round(fps["no_msaa"] / fps["no_msaa_pbr"], 3),
        "frame_ms": stages,
        "render_fps_64x48_in_place": round(fps["tiny"], 2),
        "render_fps_64x48_rebuild": round(fps["tiny_rebuild"], 2),
        "render_speedup_in_place_64x48": round(fps["tiny"] / fps["tiny_rebuild"], 3),
        "mp4_seconds": seconds,
        "mp4_frames": info.frames,
        "mp4_10s_wall_s" if not quick else "mp4_wall_s": round(mp4_s, 2),
        "mp4_realtime_factor": round(mp4_s / seconds, 3),
        "mp4_stage_s": {k: round(v, 2) for k, v in info.timings.items()},
        "mouth_width_u_mm": round(widths["u"], 1),
        "mouth_width_i_mm": round(widths["i"], 1),
        "mouth_width_ratio_u_i": round(widths["u"] / widths["i"], 3),
        "gl_renderer": _gl_renderer(),
    }
    for k, v in figures.items():
        print(f"{k:>26}: {v}")
    emit("face", figures)


def _gl_renderer() -> str:
    from face.default_head import load_default_face
    from face.render import Renderer

    with Renderer(load_default_face(), 16, 16) as r:
        r._renderer._platform.make_current()
        from OpenGL import GL

        return str(GL.glGetString(GL.GL_RENDERER).decode())


if __name__ == "__main__":
    main()
