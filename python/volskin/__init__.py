"""volskin: gives skinned, animated creatures back the volume that linear blend skinning loses.

The command-line tool's commands as functions, with its options as keyword arguments
(``--gamma-exponent 2`` is ``gamma_exponent=2``, a flag is ``True``, a repeatable option a list),
returning its JSON report as a dict::

    import volskin
    report = volskin.bake("Fox.glb", "out/", format="pc2", method="normal")
    fox = volskin.Character("Fox.glb", contact_scope="frame")
    corrected = fox.correct("Run", 0.5)          # (n, 3) float64, world space, render vertex order

Errors are :class:`Error` (:class:`InputError`, :class:`OptionError`, :class:`OutputError`)
carrying the CLI's one-line message (what ``volskin`` prints after ``volskin: error:``).
The GIL is released while volskin computes. See docs/python.md.
"""
import json as _json

from . import _volskin
from ._volskin import Error, InputError, OptionError, OutputError

__all__ = ["Error", "InputError", "OptionError", "OutputError", "Character", "CorrectiveTargets", "info", "check",
           "segment", "bake", "run"]


def _arguments(options):
    """CLI arguments from keyword arguments: name_with_underscores=value -> --name-with-underscores value."""
    args = []
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        if value is None or value is False:
            continue
        if value is True:
            args.append(flag)
        elif isinstance(value, (list, tuple)):
            if key == "format":
                args += [flag, ",".join(str(v) for v in value)]
            else:
                for v in value:
                    args += [flag, str(v)]
        else:
            args += [flag, str(value)]
    return args


def run(*args):
    """Runs ``volskin ARGS...`` in this process; returns (exit code, what it printed on stdout).

    Raises Error (or a subclass) with the CLI's message where the CLI exits with 2 or 3."""
    return _volskin.run([str(a) for a in args])


def _json_command(command, positional, options):
    code, out = run(command, *positional, *_arguments(options), "--json")
    report = _json.loads(out) if out.strip() else {}
    if isinstance(report, dict):
        report.setdefault("exit_code", code)
    return report


def info(asset, **options):
    """volskin info ASSET: meshes, skins, clips, welded topology, how much volume each clip loses.

    Returns the ``--json`` report as a dict."""
    return _json_command("info", [asset], options)


def check(asset, **options):
    """volskin check ASSET: validates manifoldness (exact predicates). Returns the ``--json`` report
    (``report["ok"]``; ``report["exit_code"]`` is 1 when problems were found)."""
    return _json_command("check", [asset], options)


def segment(asset, output, **options):
    """volskin segment ASSET -o OUTPUT: segments the welded surface into regions and writes the
    RegionMesh (.om). Returns the ``--json`` report."""
    return _json_command("segment", [asset, "-o", output], options)


def bake(asset, output, **options):
    """volskin bake ASSET -o OUTPUT: every frame of every clip skinned, corrected and written
    (glTF morph targets, PC2 caches, reports). Returns report.json as a dict.

    Example: ``volskin.bake("Fox.glb", "out", format=["glb", "pc2"], clip=["Run"], fps=24)``."""
    return _json_command("bake", [asset, "-o", output], options)


class Character(_volskin.Character):
    """A loaded glTF character and its correction model, corrected one frame at a time.

    Keyword arguments are the bake's options (method, strength, gamma_exponent, segment, regions,
    region_settings, contact, contact_distance, skinning, open, ...): a frame corrected here equals
    the bake's frame with the same options bit for bit, except that contact handling is decided per
    frame (the bake's ``contact_scope="frame"``).

    Methods (``part`` selects the skinned node, default 0; results are (n, 3) float64 arrays of
    render vertices, world space, the glTF mesh's vertex order):

    - ``correct(clip, time)``: the file's pose at ``time`` seconds of ``clip`` (name or index;
      None: the default pose), skinned and corrected.
    - ``correct_joints(joints)``: one (k, 3, 4) or (k, 4, 4) array per part of joint matrices
      (world joint matrix times inverse bind matrix, row-major).
    - ``correct_positions(positions, joints=None)``: posed positions a host computed ((n, 3),
      float64 or float32; a list with one per part when the character has several).
    - ``base()``: the uncorrected (skinned or given) positions of the last frame.
    - ``volumes()``: dict of the last frame's region volumes (rest, target, before, after).
    - ``frame_times(clip, fps=30)``, ``clips``, ``parts``, ``vertex_count()``, ``joint_count()``,
      ``warnings``.
    """

    def __init__(self, path, **options):
        super().__init__(str(path), _arguments(options))

    @staticmethod
    def from_arrays(positions, triangles, joints, weights, name="mesh", joint_names=None, **options):
        """A character from a host's mesh (e.g. Blender's): rest positions (n, 3) in world space (the
        bind shape), triangles (m, 3), per vertex ``joints`` (n, w) int and ``weights`` (n, w).

        Every joint's bind matrix is the identity, so the joint matrices ``correct_joints`` and
        ``correct_positions`` take are world-space maps from the rest shape to the pose. Welding,
        components, regions and the bind volume V0 are computed as for a glTF file; raises
        InputError naming ``name`` for unusable arrays. ``joint_names`` (optional, one per joint
        index) name the joints, and so the regions of ``segment="joints"`` or ``"bones"``
        (else joint0, joint1, ...)."""
        import numpy as np
        return _volskin.Character.from_arrays(np.asarray(positions, dtype=np.float64), np.asarray(triangles),
                                              np.asarray(joints), np.asarray(weights, dtype=np.float64),
                                              str(name), _arguments(options),
                                              [str(n) for n in (joint_names or [])])


class CorrectiveTargets(_volskin.CorrectiveTargets):
    """Corrective morph targets of one part of a :class:`Character`, recorded frame by frame and
    compressed exactly as ``volskin bake --format glb`` compresses its glTF morph targets (the same
    C++ code: same frames and options give the same targets and weights).

    ``CorrectiveTargets(character, frames, part=0)`` holds ``frames`` frames (in memory, 24 bytes per
    welded vertex and frame). After each ``character.correct*`` call, ``add()`` records that frame's
    correction in bind space: δ = A⁻¹ (corrected − base), A the blended linear part of the frame's
    joint matrices, so that skinning ``rest + δ`` with them gives the corrected frame (returns the
    number of vertices whose A is near-singular, left at δ = 0). Then
    ``compress(clip_frames, tolerance=1e-4, max_targets=64)`` (``clip_frames``: the frame count of
    each clip, in recording order, summing to ``frames``) returns a dict:

    - ``targets``: (K, n, 3) float32, bind-space deltas per render vertex (for a
      :meth:`Character.from_arrays` character: world space, the rest shape's frame),
    - ``weights``: one (F_clip, K) float32 array per clip, every weight within [-1, 1],
    - ``count`` (K), ``max_error`` (the largest vertex error of targets × weights over every frame,
      relative to ``scale``, the rest shape's bounding-box diagonal), ``met_tolerance``,
      ``tolerance``, ``near_singular``, ``warnings``.

    Raises OptionError for a character skinned with ``skinning="dqs"`` (targets apply before linear
    blend skinning)."""

    def __init__(self, character, frames, part=0):
        super().__init__(character, int(frames), int(part))

    def compress(self, clip_frames, tolerance=1e-4, max_targets=64):
        return super().compress([int(f) for f in clip_frames], float(tolerance), int(max_targets))


for _f, _command in ((info, "info"), (check, "check"), (segment, "segment"), (bake, "bake")):
    _f.__doc__ += "\n\nKeyword arguments are the command's options:\n\n" + _volskin.help(_command)
Character.__doc__ += "\n\nThe bake's options:\n\n" + _volskin.help("bake")
