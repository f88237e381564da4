"""Bad input, as a new user gives it: every case runs `objattn` as a
process of its own (a real subprocess, or one forked from a server that
imported the heavy modules once: tests/cli_runner.py) and must end with a one-line error naming the key or file (exit
code 2, argparse's convention), or with the documented safe result, and never
with a Python traceback. The cases run in parallel (a few at a time): most
stop before pydrake or torch is imported.
"""

from __future__ import annotations

import dataclasses
import os
import re
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from cli_runner import run_cli

ROOT = Path(__file__).resolve().parents[1]
POUR = (ROOT / "diagrams" / "pour.yaml").read_text()
POUR_FILE = str(ROOT / "diagrams" / "pour.yaml")
SWEEP = str(ROOT / "diagrams" / "sweep.yaml")
SWEEP_TEXT = (ROOT / "diagrams" / "sweep.yaml").read_text()
POLICY = str(ROOT / "policies" / "pour.pt")
NOVISION = str(ROOT / "policies" / "pour_novision.pt")
SWEEP_POLICY = str(ROOT / "policies" / "sweep.pt")
ATT_POUR = str(ROOT / "attention" / "pour_brown.pt")
RAWPIX = str(ROOT / "models" / "perception" / "rawpixels_brown.pt")
RAWPOL = str(ROOT / "policies" / "pour_rawpixels.pt")
ATT_SWEEP = str(ROOT / "attention" / "sweep_orange_dustpan.pt")
WORKERS = 3  # subprocesses at a time (2 cores; most cases only wait on imports)


@dataclasses.dataclass
class Case:
    id: str
    argv: list  # after `objattn`; "{tmp}" is the shared scratch directory
    match: str  # regex the stderr must contain (it names the key or file)
    code: int = 2
    interrupt_after: str | None = None  # send SIGINT once stderr shows this
    check: object = None  # extra check(tmp, stdout, stderr)


def scene(case_id, yaml_text, match, *, cmd=("robot-info",), code=2, check=None):
    """A case whose scenario is inline YAML."""
    return Case(case_id, [*cmd, "--scenario_text", yaml_text], match, code, check=check)


def obj(extra: str, kind: str = "mug") -> str:
    """One object on the table (the pour mug) with `extra` fields."""
    variant = "variant: brown, " if kind == "mug" else ""
    return (f"objects:\n  - {{name: thing, kind: {kind}, {variant}role: target, "
            f"xy_yaw: [0.7, -0.1, 0]{', ' + extra if extra else ''}}}\n")


def mesh(extra: str = "", path: str = "{tmp}/box.obj") -> str:
    return "held: {kind: none}\n" + obj(f"mesh: {{path: {path}{', ' + extra if extra else ''}}}",
                                        kind="mesh")


SIM0 = ("simulate", "--duration", "0", "--quiet")


def no_file(name):
    def check(tmp, out, err):
        assert not list(Path(tmp).rglob(name)), f"{name} was left behind"
    return check


CASES = [
    # 1. NaN and infinity: every float of the scenario and of the command line.
    scene("nan-plant-time-step", "plant_time_step: .nan", r"plant_time_step: nan is not a finite"),
    scene("nan-xy-yaw", obj("", kind="bottle").replace("[0.7, -0.1, 0]", "[.nan, -0.1, 0]"),
          r"objects\[0\]\.xy_yaw\[0\]: nan is not a finite"),
    scene("inf-xy-yaw", obj("", kind="bottle").replace("[0.7, -0.1, 0]", "[0.7, .inf, 0]"),
          r"objects\[0\]\.xy_yaw\[1\]: inf is not a finite"),
    scene("nan-region-low", obj("region: {low: [.nan, -0.2, 0], high: [0.8, 0, 0]}", kind="bottle"),
          r"objects\[0\]\.region\.low\[0\]: nan is not a finite"),
    scene("nan-key-intensity", "lighting: {key_intensity: .nan}",
          r"lighting\.key_intensity: nan is not a finite"),
    scene("inf-camera-intensity", "lighting: {camera_intensity: .inf}",
          r"lighting\.camera_intensity: inf is not a finite"),
    scene("neg-inf-top-height", "table: {top_height: -.inf}", r"table\.top_height: -inf is not"),
    scene("nan-fps", "camera: {fps: .nan}", r"camera\.fps: nan is not a finite"),
    scene("nan-almond-mass", "held: {almond_mass: .NaN}", r"held\.almond_mass: nan is not"),
    scene("nan-torso-lift", "pr2: {torso_lift: .nan}", r"pr2\.torso_lift: nan is not a finite"),
    scene("nan-arm-q0", "pr2: {right_arm_q0: [.nan, 0, 0, 0, 0, 0, 0]}",
          r"pr2\.right_arm_q0\[0\]: nan"),
    scene("inf-duration-key", "simulation_duration: .inf", r"simulation_duration: inf is not"),
    scene("nan-mesh-scale", mesh("scale: .nan"), r"objects\[0\]\.mesh\.scale: nan is not"),
    Case("duration-inf", ["simulate", "--duration", "inf"], r"--duration: 'inf' is not a finite"),
    Case("duration-nan", ["simulate", "--duration", "nan"], r"--duration: 'nan' is not a finite"),
    Case("duration-negative", ["simulate", "--duration", "-1"], r"--duration -1 must be in \[0, 600\]"),
    Case("duration-huge", ["simulate", "--duration", "1e9"], r"--duration 1e\+09 must be in"),
    Case("duration-text", ["simulate", "--duration", "abc"], r"--duration: 'abc' is not a number"),
    # 2. Values that used to end in a traceback.
    scene("fps-zero", "camera: {fps: 0}", r"camera\.fps: 0\.0 must be in \(0, 60\] Hz"),
    scene("fps-negative", "camera: {fps: -10}", r"camera\.fps: -10\.0 must be in"),
    scene("clip-near-above-far", "camera: {clip_near: 2.0, clip_far: 1.0}",
          r"camera\.clip_near: 2\.0 must be below clip_far 1\.0"),
    scene("clip-near-zero", "camera: {clip_near: 0}", r"camera\.clip_near: 0\.0 must be in \(0"),
    scene("fov-zero", "camera: {horizontal_fov_deg: 0}",
          r"camera\.horizontal_fov_deg: 0\.0 must be in \[1, 170\] deg"),
    scene("fov-180", "camera: {horizontal_fov_deg: 180}", r"camera\.horizontal_fov_deg: 180"),
    scene("table-size-zero", "table: {size_xy: [0, 0]}", r"table\.size_xy\[0\]: 0\.0 must be in"),
    scene("table-size-length", "table: {size_xy: [1.0]}", r"table\.size_xy: \[1\.0\] needs 2"),
    scene("table-rgba-length", "table: {rgba: [1, 0, 0]}", r"table\.rgba: \[1\.0, 0\.0, 0\.0\] needs 4"),
    scene("table-rgba-range", "table: {rgba: [2, 0, 0, 1]}", r"table\.rgba\[0\]: 2\.0 must be in \[0, 1\]"),
    scene("table-thickness-zero", "table: {thickness: 0}", r"table\.thickness: 0\.0 must be in"),
    scene("table-texture-rgb", "table: {texture_rgb: [1, 1]}", r"table\.texture_rgb: .* needs 3"),
    scene("table-texture-unknown", "table: {texture: plaid}", r"table\.texture: 'plaid' is not one of"),
    scene("obj-without-normals-loads", mesh(), "", cmd=SIM0, code=0),  # as most downloads
    scene("obj-no-faces", mesh(path="{tmp}/noface.obj"), r"noface\.obj has no faces", cmd=SIM0),
    scene("obj-not-a-mesh", mesh(path="{tmp}/garbage.obj"),
          r"objects\[0\]\.mesh\.path: .*garbage\.obj is a binary file, not an OBJ"),
    scene("obj-text-not-a-mesh", mesh(path="{tmp}/notes.obj"), r"notes\.obj", cmd=SIM0),
    scene("mesh-path-directory", mesh(path="{tmp}"), r"objects\[0\]\.mesh\.path: mesh file not found"),
    scene("mesh-path-missing", mesh(path="{tmp}/nope.obj"), r"objects\[0\]\.mesh\.path: .*nope\.obj"),
    scene("mesh-mass-zero", mesh("mass: 0"), r"objects\[0\]\.mesh\.mass: 0\.0 must be in \(0, 20\] kg"),
    scene("mesh-mass-negative", mesh("mass: -1"), r"objects\[0\]\.mesh\.mass: -1\.0 must be in"),
    scene("mesh-rgba-length", mesh("rgba: [1, 0]"), r"objects\[0\]\.mesh\.rgba: .* needs 4"),
    scene("mesh-scale-1e6", mesh("scale: 1e6"),
          r"objects\[0\]\.mesh\.scale: 1000000\.0 must be in \(0, 100\] \(1 for a file in metres"),
    scene("mesh-scale-zero", mesh("scale: 0"),
          r"objects\[0\]\.mesh\.scale: 0\.0 must be in \(0, 100\]"),
    # Output locations, checked before the work starts.
    Case("record-is-directory", ["simulate", "--duration", "5", "--record", "{tmp}"],
         r"--record .*: is a directory"),
    Case("record-under-a-file", ["simulate", "--duration", "5", "--record", "{tmp}/afile/r.html"],
         r"--record .*afile/r\.html: .*afile is a file"),
    Case("record-unwritable", ["simulate", "--duration", "5", "--record", "/proc/objattn/r.html"],
         r"--record /proc/objattn/r\.html: cannot write in /proc"),
    Case("save-image-directory", ["simulate", "--save_image", "{tmp}"], r"--save_image .*is a directory"),
    Case("draw-diagram-out-dir", ["draw-diagram", "--out", "{tmp}"], r"--out .*is a directory"),
    Case("show-proposals-out", ["show-proposals", "--out", "{tmp}/afile/p.png"], r"--out .*afile"),
    Case("collect-demos-out", ["collect-demos", "--num", "1", "--out", "{tmp}"], r"--out .*is a directory"),
    Case("pretrain-data-dir-file", ["pretrain-proposals", "--data_dir", "{tmp}/afile",
                                    "--out", "{tmp}/w.pt"], r"--data_dir .*afile: exists and is not a"),
    Case("train-attention-out", ["train-attention", "--demos", "{tmp}/demos.hdf5", "--steps", "50",
                                 "--out", "{tmp}/afile/att.pt", "--quiet"],
         r"--out .*afile/att\.pt", check=no_file("att.pt.checkpoint")),
    Case("train-attention-out-dir", ["train-attention", "--demos", "{tmp}/demos.hdf5",
                                     "--out", "{tmp}/outdir", "--quiet"], r"--out .*outdir: is a dir",
         check=no_file("outdir.checkpoint")),
    Case("show-attention-record", ["show-attention", "--attention", ATT_POUR, "--out", "{tmp}/a.png",
                                   "--record", "{tmp}"], r"--record .*is a directory"),
    Case("train-policy-out", ["train-policy", "--no_vision", "--out", "{tmp}"], r"--out .*is a directory"),
    Case("train-policy-plot", ["train-policy", "--no_vision", "--out", "{tmp}/p.pt",
                               "--plot", "{tmp}/afile/x.png"], r"--plot .*afile"),
    Case("evaluate-replay-dir-file", ["evaluate", "--policy", NOVISION, "--replay_dir", "{tmp}/afile"],
         r"--replay_dir .*afile: exists and is not a directory"),
    Case("evaluate-overlay-dir", ["evaluate", "--policy", POLICY, "--overlay", "{tmp}"],
         r"--overlay .*is a directory"),
    # YAML: the numbers people write, and keys given twice.
    scene("yaml-1e-3-accepted", "held: {almond_mass: 1e-3}\ncamera: {fps: 5E+0}", "", code=0),
    scene("yaml-1e6-is-a-number", "held: {almond_mass: 1e6}",
          r"held\.almond_mass: 1000000\.0 must be in \(0, 0\.1\] kg"),
    scene("duplicate-top-key", "random_seed: 1\nrandom_seed: 2", r"line 2: duplicate key 'random_seed'"),
    scene("duplicate-nested-key", "camera: {fps: 10, fps: 20}", r"duplicate key 'fps'"),
    scene("duplicate-object-key", "objects:\n  - name: a\n    name: b\n", r"line 3: duplicate key 'name'"),
    # 3. What used to exit 0 with a wrong or empty answer.
    Case("policy-nan-weights", ["evaluate", "--policy", "{tmp}/nan_policy.pt", "--replay_dir", "none",
                                "--positions", "1", "--quiet"],
         r"nan_policy\.pt: mlp\.0\.weight holds non-finite values"),
    Case("eval-attention-zero-frames",
         ["eval-attention", "--attention", ATT_POUR, "--episodes", "1", "--quiet",
          "--scenario_text", POUR + "pr2: {head_pan: 1.3}\n"],
         r"no target \(mug\) was visible .* nothing to score"),
    Case("pour-attention-on-sweep", ["eval-attention", "--attention", ATT_POUR, "--scenario_file", SWEEP],
         r"pour_brown\.pt has 1 vector\(s\) \['mug'\] but the scenario's role-target objects are 2"),
    Case("sweep-attention-on-pour", ["eval-attention", "--attention", ATT_SWEEP],
         r"sweep_orange_dustpan\.pt has 2 vector\(s\)"),
    Case("pour-attention-on-an-orange",
         ["eval-attention", "--attention", ATT_POUR, "--scenario_text",
          "task: sweep\nheld: {kind: sweeper}\n" + obj("", kind="fruit").replace("role", "variant: orange, role")],
         r"pour_brown\.pt: vector 0 is named 'mug', the scenario's target 0 is 'thing' \(fruit orange\)"),
    Case("eval-attention-unknown-target", ["eval-attention", "--attention", ATT_POUR, "--targets", "cup"],
         r"--targets \['cup'\] are not objects"),
    Case("train-attention-steps-0", ["train-attention", "--demos", "{tmp}/demos.hdf5", "--steps", "0",
                                     "--out", "{tmp}/s0.pt"],
         r"--steps: 0 must be in \[1, 1000000\] \(0 steps would write an untrained file\)",
         check=no_file("s0.pt")),
    Case("train-attention-names-count", ["train-attention", "--demos", "{tmp}/demos.hdf5",
                                         "--names", "a,b,c", "--out", "{tmp}/n.pt"],
         r"--names 'a,b,c' must be 1 distinct non-empty name\(s\), one per vector \(--vectors 1\)"),
    Case("train-attention-names-dup", ["train-attention", "--demos", "{tmp}/demos.hdf5", "--vectors",
                                       "2", "--names", "a,a", "--out", "{tmp}/n.pt"], r"--names 'a,a'"),
    Case("train-attention-stale-checkpoint",
         ["train-attention", "--demos", "{tmp}/demos.hdf5", "--steps", "10", "--out", "{tmp}/stale.pt",
          "--quiet"],
         r"stale\.pt\.checkpoint' is at step 40 of a 40-step run, beyond the 10 steps asked for: "
         r"give --steps 40", check=no_file("stale.pt")),
    Case("train-attention-vectors-0", ["train-attention", "--demos", "{tmp}/demos.hdf5", "--vectors", "0",
                                       "--out", "{tmp}/v.pt"], r"--vectors: 0 must be in \[1, 16\]"),
    Case("train-attention-demos-missing", ["train-attention", "--demos", "{tmp}/nope.hdf5",
                                           "--out", "{tmp}/a.pt"], r"--demos .*nope\.hdf5: file not found"),
    Case("train-attention-box-without-crop", ["train-attention", "--demos", "{tmp}/demos.hdf5",
                                              "--box", "1,2,3,4", "--out", "{tmp}/a.pt"],
         r"--box '1,2,3,4' is used with --init_crop only"),
    Case("train-attention-bad-box", ["train-attention", "--demos", "{tmp}/demos.hdf5", "--init_crop",
                                     "{tmp}/afile", "--box", "5,5,1,1", "--out", "{tmp}/a.pt"],
         r"--box '5,5,1,1' must be x0,y0,x1,y1 with x1 > x0"),
    scene("task-fly", "task: fly", r"task: 'fly' is not one of pour, sweep"),
    scene("role-boss", obj("", kind="bottle").replace("role: target", "role: boss"),
          r"objects\[0\]\.role: 'boss' is not one of target, distractor, clutter"),
    scene("mesh-block-on-mug", obj("mesh: {path: x.obj}"),
          r"objects\[0\]\.mesh: a mesh block on kind 'mug' would be ignored"),
    scene("variant-choices-on-dustpan", obj("variant_choices: [a]", kind="dustpan"),
          r"objects\[0\]\.variant_choices: kind 'dustpan' has no variants"),
    scene("mug-variant-unknown", obj("").replace("variant: brown", "variant: purple"),
          r"objects\[0\]\.variant: 'purple' is not a mug variant \(brown"),
    scene("fruit-variant-choice-unknown", obj("variant_choices: [orange, kiwi]", kind="fruit"),
          r"objects\[0\]\.variant_choices\[1\]: 'kiwi' is not a fruit variant"),
    scene("zero-almonds-evaluate", POUR.replace("num_almonds: 8", "num_almonds: 0"),
          r"held\.num_almonds: 0: the pour success check cannot judge", cmd=("evaluate", "--policy",
                                                                             NOVISION)),
    scene("held-sweeper-evaluate", POUR.replace("kind: bottle, num_almonds: 8", "kind: sweeper"),
          r"held\.kind: 'sweeper': the pour success check", cmd=("evaluate", "--policy", NOVISION)),
    scene("mug-off-the-table", obj("").replace("[0.7, -0.1, 0]", "[3.0, -0.1, 0]"),
          r"objects\[0\]\.xy_yaw: \(3, -0\.1\) is off the table top \(x in \[0\.45, 1\.05\]"),
    scene("mug-region-off-the-table", obj("region: {low: [0.6, -0.2, 0], high: [0.9, 0.9, 0]}"),
          r"objects\[0\]\.region: \(0\.9, 0\.9\) is off the table top"),
    scene("clutter-region-off", "clutter: {region: {low: [0.5, -3, 0], high: [0.9, 0, 0]}}",
          r"clutter\.region: \(0\.5, -3\) is off the table top"),
    Case("attention-on-no-vision-policy", ["evaluate", "--policy", NOVISION, "--attention", ATT_POUR],
         r"--attention .*pour_brown\.pt: .*pour_novision\.pt is a no-vision policy"),
    Case("attention-vectors-mismatch", ["evaluate", "--policy", POLICY, "--attention", ATT_SWEEP],
         r"sweep_orange_dustpan\.pt has 2 vector\(s\); the policy .*pour\.pt was trained on 1"),
    scene("almonds-5000", "held: {num_almonds: 5000}",
          r"held\.num_almonds: 5000 must be in \[0, 100\] \(each almond is a simulated body"),
    scene("camera-4000x3000", "camera: {width: 4000, height: 3000}",
          r"camera: size 4000x3000 must be within 16x16 \.\. 1280x960 \(every frame is rendered"),
    scene("camera-zero-width", "camera: {width: 0}", r"camera: size 0x240 must be positive"),
    scene("clutter-500", "clutter: {count_min: 0, count_max: 500}", r"clutter\.count_max: 500 must be <= 20"),
    scene("clutter-min-above-max", "clutter: {count_min: 3, count_max: 1}", r"clutter: need 0 <= count_min"),
    # Beyond the issue: more scenario mistakes.
    scene("unknown-kind", obj("", kind="spaceship").replace("variant: brown, ", ""),
          r"objects\[0\]\.kind: 'spaceship' is not one of"),
    scene("unknown-key", "camera: {widht: 3}", r"camera\.widht: unknown key \(known: frame, width"),
    scene("wrong-type", "camera: {width: wide}", r"camera\.width: expected an integer, got 'wide'"),
    scene("negative-seed", "random_seed: -1", r"random_seed: -1 must be in \[0, 2\*\*31\)"),
    scene("plant-step-huge", "plant_time_step: 0.5", r"plant_time_step: 0\.5 must be in \[1e-05, 0\.05\] s"),
    scene("finger-angle", "pr2: {finger_angle: 2}", r"pr2\.finger_angle: 2\.0 must be in \[0, 0\.548\]"),
    scene("counterbalance-unknown", "pr2: {counterbalance: springs}", r"pr2\.counterbalance: 'springs'"),
    scene("lights-off", "lighting: {key_intensity: 0, camera_intensity: 0}",
          r"lighting: key_intensity and camera_intensity are both 0: the images would be black"),
    scene("held-kind-cup", "held: {kind: cup}", r"held\.kind: 'cup' is not bottle\|sweeper\|none"),
    scene("almond-radius-huge", "held: {almond_radius: 0.05}", r"held\.almond_radius: 0\.05 must be in"),
    scene("object-scale-zero", obj("scale: 0", kind="bottle"), r"objects\[0\]\.scale: 0\.0 must be in \[0\.05, 20\]"),
    scene("duplicate-object-names", "objects:\n  - {name: a, kind: bottle, xy_yaw: [0.7, 0, 0]}\n"
                                    "  - {name: a, kind: bottle, xy_yaw: [0.8, 0, 0]}\n",
          r"objects\[1\]\.name: 'a' is used twice"),
    scene("xy-yaw-length", obj("", kind="bottle").replace("[0.7, -0.1, 0]", "[0.7, -0.1]"), r"objects\[0\]\.xy_yaw: needs"),
    scene("not-yaml", "camera: {fps: [", r"<scenario text>: line 1: not valid YAML"),
    scene("top-level-list", "- 1\n- 2", r"<top level>: expected a mapping"),
    Case("scenario-file-missing", ["robot-info", "--scenario_file", "{tmp}/nope.yaml"],
         r"scenario file not found: .*nope\.yaml"),
    Case("scenario-file-directory", ["robot-info", "--scenario_file", "{tmp}"], r"is a directory, not a YAML"),
    Case("scenario-file-binary", ["robot-info", "--scenario_file", "{tmp}/garbage.obj"],
         r"garbage\.obj: not a text \(UTF-8\) file"),
    Case("scenario-name-missing", ["robot-info", "--scenario_name", "nosuch"],
         r"pour\.yaml: no scenario named 'nosuch'"),
    # The moving dustpan (scenario dustpan_move).
    scene("dustpan-move-distance-order", SWEEP_TEXT + "dustpan_move: {distance: [0.2, 0.1]}",
          r"dustpan_move\.distance: low 0\.2 exceeds high 0\.1"),
    scene("dustpan-move-distance-zero", SWEEP_TEXT + "dustpan_move: {distance: [0, 0.1]}",
          r"dustpan_move\.distance\[0\]: 0\.0 must be in \(0, 0\.3\] m"),
    scene("dustpan-move-distance-far", SWEEP_TEXT + "dustpan_move: {distance: [0.05, 2]}",
          r"dustpan_move\.distance\[1\]: 2\.0 must be in \(0, 0\.3\] m"),
    scene("dustpan-move-distance-length", SWEEP_TEXT + "dustpan_move: {distance: [0.05]}",
          r"dustpan_move\.distance: \[0\.05\] needs \(low, high\)"),
    scene("dustpan-move-time-past-episode", SWEEP_TEXT + "dustpan_move: {time: [0, 9]}",
          r"dustpan_move\.time\[1\]: 9\.0 must be in \[0, 5\] s"),
    scene("dustpan-move-time-negative", SWEEP_TEXT + "dustpan_move: {time: [-1, 2]}",
          r"dustpan_move\.time\[0\]: -1\.0 must be in \[0, 5\] s"),
    scene("dustpan-move-direction", SWEEP_TEXT + "dustpan_move: {direction_deg: [0, 400]}",
          r"dustpan_move\.direction_deg\[1\]: 400\.0 must be in \[-360, 360\] deg"),
    scene("dustpan-move-duration-zero", SWEEP_TEXT + "dustpan_move: {duration: 0}",
          r"dustpan_move\.duration: 0\.0 must be in \(0, 5\] s"),
    scene("dustpan-move-nan", SWEEP_TEXT + "dustpan_move: {distance: [.nan, 0.1]}",
          r"dustpan_move\.distance\[0\]: nan is not a finite"),
    scene("dustpan-move-unknown-key", SWEEP_TEXT + "dustpan_move: {speed: 1}",
          r"dustpan_move\.speed: unknown key \(known: distance, time, direction_deg, duration\)"),
    scene("dustpan-move-on-pour", "dustpan_move: {}",
          r"dustpan_move: needs task: sweep with exactly one target dustpan, got task 'pour'"),
    # Beyond the issue: artifacts and options.
    Case("eval-proposals-wrong-file", ["eval-proposals", "--weights", ATT_POUR, "--data_dir",
                                       "{tmp}/evp"], r"pour_brown\.pt' has format .*attention",
         check=no_file("evp")),
    scene("camera-frame-unknown", "camera: {frame: nosuch_frame}",
          r"no frame 'nosuch_frame' \(camera\.frame: one of .*high_def_optical_frame"),
    scene("facts-file-missing", "pr2: {facts_file: /nonexistent/facts.yaml}",
          r"PR2 facts file not found: /nonexistent/facts\.yaml"),
    scene("mug-without-variant", "objects: [{name: a, xy_yaw: [0.7, 0, 0]}]",
          r"objects\[0\]\.variant: '' is not a mug variant"),
    Case("policy-missing", ["evaluate", "--policy", "{tmp}/nope.pt"], r"--policy .*nope\.pt: file not found"),
    Case("policy-not-a-policy", ["evaluate", "--policy", "{tmp}/afile"], r"afile' could not be read"),
    Case("policy-is-attention", ["evaluate", "--policy", ATT_POUR], r"pour_brown\.pt is not a drake_objattn"),
    Case("attention-is-policy", ["eval-attention", "--attention", POLICY], r"pour\.pt' has format"),
    Case("attention-missing", ["show-attention", "--attention", "{tmp}/nope.pt", "--out", "{tmp}/x.png"],
         r"--attention .*nope\.pt: file not found"),
    Case("evaluate-on-sweep", ["evaluate", "--policy", NOVISION, "--scenario_file", SWEEP],
         r"pour_novision\.pt is a pour policy, the scenario is a sweep scenario"),
    Case("evaluate-sweep-mugs", ["evaluate", "--policy", NOVISION, "--scenario_file", SWEEP,
                                 "--mugs", "pink"],
         r"--mugs pink: a sweep scenario has no mug"),
    Case("evaluate-training-layouts-pour", ["evaluate", "--policy", NOVISION,
                                            "--training_layouts"],
         r"--training_layouts: only the sweep evaluates on its training layouts"),
    Case("evaluate-training-layouts-past-the-end",
         ["evaluate", "--policy", SWEEP_POLICY, "--scenario_file", SWEEP, "--training_layouts",
          "--first_position", "59", "--positions", "2"],
         r"--training_layouts: .*sweep\.pt records 60 GPS training layout\(s\); "
         r"--first_position 59 --positions 2 asks for up to layout 60"),
    Case("train-policy-task-scenario", ["train-policy", "--task", "pour", "--no_vision",
                                        "--scenario_file", SWEEP, "--out", "{tmp}/p.pt"],
         r"--task pour: the scenario is a sweep scenario"),
    # A --scenario_file given is kept, not swapped for the task's default.
    Case("train-policy-sweep-on-pour-file", ["train-policy", "--task", "sweep", "--no_vision",
                                             "--scenario_file", POUR_FILE, "--out", "{tmp}/p.pt"],
         r"--task sweep: the scenario is a pour scenario"),
    Case("train-policy-mug-scales-sweep", ["train-policy", "--task", "sweep", "--no_vision",
                                           "--mug_scales", "0.8,1", "--out", "{tmp}/p.pt"],
         r"--mug_scales: the scaled training mugs are for --task pour"),
    Case("train-policy-object-state-pour", ["train-policy", "--task", "pour", "--object_state",
                                            "--no_vision", "--out", "{tmp}/p.pt"],
         r"--object_state: the local controllers that see the orange are MDGPS's"),
    Case("train-policy-dagger-pour", ["train-policy", "--task", "pour", "--method", "dagger",
                                      "--no_vision", "--out", "{tmp}/p.pt"],
         r"--method dagger: the re-planning teacher is the sweep's, not --task pour"),
    Case("train-policy-beta-without-dagger", ["train-policy", "--task", "sweep", "--no_vision",
                                              "--beta_decay", "0.5", "--out", "{tmp}/p.pt"],
         r"--beta_decay: a DAgger option; give --method dagger"),
    Case("train-policy-beta-range", ["train-policy", "--task", "sweep", "--method", "dagger",
                                     "--no_vision", "--beta_decay", "2", "--out", "{tmp}/p.pt"],
         r"--beta_decay: .*2 must be in \[0, 1\]"),
    Case("train-policy-dagger-samples", ["train-policy", "--task", "sweep", "--method", "dagger",
                                         "--no_vision", "--samples", "3", "--out", "{tmp}/p.pt"],
         r"--samples: not a DAgger option"),
    Case("train-policy-dagger-init-var", ["train-policy", "--task", "sweep", "--method", "dagger",
                                          "--no_vision", "--init_var", "1", "--out", "{tmp}/p.pt"],
         r"--init_var: not a DAgger option"),
    Case("train-policy-init-var-range", ["train-policy", "--task", "sweep", "--no_vision",
                                         "--init_var", "0", "--out", "{tmp}/p.pt"],
         r"--init_var: .*0 must be in \[1e-06, 100\]"),
    Case("train-policy-teacher-pour", ["train-policy", "--task", "pour", "--no_vision",
                                       "--teacher", "search", "--out", "{tmp}/p.pt"],
         r"--teacher search: the plan, search or robust nominal is for MDGPS on --task sweep"),
    Case("train-policy-method-unknown", ["train-policy", "--method", "ppo", "--no_vision",
                                         "--out", "{tmp}/p.pt"],
         r"--method: invalid choice: 'ppo'"),
    Case("train-policy-mug-scales-range", ["train-policy", "--no_vision", "--mug_scales", "0.2",
                                           "--out", "{tmp}/p.pt"],
         r"--mug_scales: scale 0\.2 must be in \[0\.5, 1\.5\]"),
    Case("train-policy-train-steps", ["train-policy", "--no_vision", "--train_steps", "0",
                                      "--out", "{tmp}/p.pt"],
         r"--train_steps"),
    Case("train-policy-hidden-zero", ["train-policy", "--no_vision", "--hidden", "80,0",
                                      "--out", "{tmp}/p.pt"],
         r"--hidden: layer width 0 must be in \[1, 4096\]"),
    Case("train-policy-hidden-word", ["train-policy", "--no_vision", "--hidden", "80,wide",
                                      "--out", "{tmp}/p.pt"],
         r"--hidden: layer width 'wide' is not an integer"),
    Case("evaluate-unknown-mug", ["evaluate", "--policy", NOVISION, "--mugs", "brown,teal"],
         r"unknown mug\(s\) \['teal'\]"),
    Case("evaluate-positions-0", ["evaluate", "--policy", NOVISION, "--positions", "0"],
         r"--positions: 0 must be in \[1, 1000\]"),
    Case("evaluate-first-position-negative", ["evaluate", "--policy", NOVISION,
                                              "--first_position", "-1"],
         r"--first_position: -1 must be in \[0, 100000\]"),
    Case("evaluate-workers-0", ["evaluate", "--policy", NOVISION, "--workers", "0"], r"--workers: 0 must be"),
    Case("evaluate-executor-dask", ["evaluate", "--policy", NOVISION, "--executor", "dask"],
         r"--executor: invalid choice: 'dask'"),
    Case("eval-attention-ray-address-without-ray", ["eval-attention", "--attention", ATT_POUR,
                                                    "--ray_address", "127.0.0.1:6379"],
         r"--ray_address '127.0.0.1:6379' needs --executor ray"),
    Case("collect-demos-workers-0", ["collect-demos", "--out", "{tmp}/d.hdf5", "--workers", "0"],
         r"--workers: 0 must be"),
    Case("eval-attention-episodes-0", ["eval-attention", "--attention", ATT_POUR, "--episodes", "0"],
         r"--episodes: 0 must be in \[1, 10000\]"),
    Case("collect-demos-features", ["collect-demos", "--features", "pixels", "--out", "{tmp}/d.hdf5"],
         r"--features 'pixels' must be shared\[:16\] or context"),
    Case("collect-demos-num-0", ["collect-demos", "--num", "0", "--out", "{tmp}/d.hdf5"],
         r"--num: 0 must be in \[1, 1000\]"),
    Case("train-policy-task", ["train-policy", "--task", "fly", "--no_vision", "--out", "{tmp}/p.pt"],
         r"--task 'fly' is not supported \(pour, sweep\)"),
    Case("train-policy-both", ["train-policy", "--no_vision", "--attention", ATT_POUR, "--out",
                               "{tmp}/p.pt"], r"give --attention FILE, --rawpixels FILE .*or --no_vision"),
    Case("train-policy-rawpixels-novision", ["train-policy", "--no_vision", "--rawpixels", RAWPIX,
                                             "--out", "{tmp}/p.pt"],
         r"not --no_vision and --rawpixels together", check=no_file("p.pt*")),
    Case("train-policy-rawpixels-attention", ["train-policy", "--attention", ATT_POUR, "--rawpixels",
                                              RAWPIX, "--out", "{tmp}/p.pt"],
         r"not --attention and --rawpixels together", check=no_file("p.pt*")),
    Case("train-policy-rawpixels-missing", ["train-policy", "--rawpixels", "{tmp}/nope.pt", "--out",
                                            "{tmp}/p.pt"], r"--rawpixels .*nope\.pt: file not found"),
    Case("train-policy-rawpixels-wrong-kind", ["train-policy", "--rawpixels", POLICY, "--out",
                                               "{tmp}/p.pt"],
         r"raw-pixel model file .*pour\.pt is not a drake_objattn\.rawpixels/1 file",
         check=no_file("p.pt*")),
    Case("evaluate-rawpixels-attention", ["evaluate", "--policy", RAWPOL, "--attention", ATT_POUR,
                                          "--mugs", "brown", "--positions", "1"],
         r"is a raw-pixel policy .*leave --attention out"),
    Case("pretrain-rawpixels-heldout", ["pretrain-rawpixels", "--num_images", "10", "--heldout", "10",
                                        "--out", "{tmp}/r.pt"], r"--heldout 10 must be below --num_images 10"),
    Case("pretrain-rawpixels-out", ["pretrain-rawpixels", "--out", "{tmp}"], r"--out .*is a directory"),
    Case("train-policy-no-almonds", ["train-policy", "--no_vision", "--out", "{tmp}/p.pt",
                                     "--scenario_text", POUR.replace("num_almonds: 8", "num_almonds: 0")],
         r"held\.num_almonds: 0: the pour success check cannot judge", check=no_file("p.pt*")),
    Case("pretrain-epochs-0", ["pretrain-proposals", "--epochs", "0", "--out", "{tmp}/w.pt"],
         r"--epochs: 0 must be >= 1"),
    Case("paper-table-unknown-row", ["paper-table", "--rows", "pour_ours,sweep_it"],
         r"--rows 'pour_ours,sweep_it': unknown row\(s\) sweep_it; choose from pour_ours"),
    # Ctrl-C in a long command: one line, exit 130.
    Case("ctrl-c-simulate", ["simulate", "--duration", "600"], r"interrupted: no output was written", code=130,
         interrupt_after="simulate:"),
    Case("ctrl-c-train-attention",
         ["train-attention", "--demos", "{tmp}/demos.hdf5", "--steps", "1000000", "--out", "{tmp}/cc.pt"],
         r"interrupted: .*cc\.pt", code=130, interrupt_after="task attention"),
]


def _write_fixtures(tmp: Path) -> None:
    """Files the cases read: broken meshes, a NaN policy, a small demo file
    and a stale training checkpoint."""
    import torch

    (tmp / "afile").write_text("just a file\n")
    (tmp / "outdir").mkdir()
    (tmp / "box.obj").write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\n"
                                 "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    (tmp / "noface.obj").write_text("# vertices only\nv 0 0 0\nv 1 0 0\nv 0 1 0\n")
    (tmp / "garbage.obj").write_bytes(b"\x00\x01\x02\xff\xfe not a mesh at all")
    (tmp / "notes.obj").write_text("my shopping list: almonds, a mug\n")
    payload = torch.load(POLICY, map_location="cpu", weights_only=True)
    payload["state_dict"]["mlp.0.weight"][0, 0] = float("nan")
    torch.save(payload, tmp / "nan_policy.pt")
    _write_demos(tmp / "demos.hdf5")
    _write_stale_checkpoint(tmp / "demos.hdf5", tmp / "stale.pt.checkpoint", steps=40)


def _write_demos(path: Path) -> None:
    from drake_objattn.attention.demo_episode import DemoEpisode
    from drake_objattn.attention.demo_writer import write_demos
    from drake_objattn.perception.hypotheses import ObjectHypotheses

    rng = np.random.default_rng(0)
    episodes = []
    for _ in range(2):
        t = 6
        hyps = []
        for _ in range(t):
            xy = rng.uniform(0, 200, (3, 2))
            features = rng.normal(size=(3, 8))
            features /= np.linalg.norm(features, axis=1, keepdims=True)
            hyps.append(ObjectHypotheses(np.concatenate([xy, xy + 20], axis=1), rng.uniform(size=3),
                                         features, (320, 240)))
        episodes.append(DemoEpisode(
            hypotheses=hyps, q=rng.normal(size=(t, 7)), v=rng.normal(size=(t, 7)),
            ee_pos=rng.normal(size=(t, 3)), ee_vel=rng.normal(size=(t, 3)),
            actions=rng.normal(size=(t, 7)), next_ee_displacement=rng.normal(size=(t, 3)),
            gt_boxes={"mug": np.full((t, 4), 10.0, np.float32)}, rgb=None,
            attrs={"object_names": ["mug"], "seed": 0, "success": True}))
    write_demos(path, episodes, scenario_text=POUR, seed=0, code_version="test",
                env_meta={"featurizer": {"mode": "shared", "stages": [16]}})


def _write_stale_checkpoint(demos: Path, checkpoint: Path, *, steps: int) -> None:
    """What an earlier `train-attention --steps 40` left (as if killed after
    its last save), via the pipeline's own dataset and config."""
    from drake_objattn.attention.config import AttentionConfig
    from drake_objattn.attention.pipeline import dataset_from_demos
    from drake_objattn.attention.training import train_attention

    dataset, _ = dataset_from_demos([demos])
    config = AttentionConfig(num_vectors=1, feature_dim=dataset.feature_dim, state_dim=20,
                             target_dim=3)
    train_attention(dataset, config, seed=0, steps=steps, progress=False,
                    checkpoint_path=checkpoint, resume=False)


#: Cases run as real subprocesses (`python -m drake_objattn.cli`), the way a
#: user starts them; the others in processes forked from a server that
#: imported pydrake and torch once (tests/cli_runner.py), which behave the
#: same (test_forked_runs_match_real_subprocesses) at a fraction of the CPU.
COMPARED = ("nan-plant-time-step", "paper-table-unknown-row", "ctrl-c-simulate")
REAL_SUBPROCESS = (*COMPARED, "ctrl-c-train-attention")


def _run_subprocess(case: Case, tmp: Path, env: dict) -> tuple:
    argv = [a.replace("{tmp}", str(tmp)) for a in case.argv]
    cmd = [sys.executable, "-m", "drake_objattn.cli", *argv]
    start = time.perf_counter()
    if case.interrupt_after is None:
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
                              stdin=subprocess.DEVNULL)
        return proc.returncode, proc.stdout, proc.stderr, time.perf_counter() - start
    err_path = tmp / f"{case.id}.stderr"
    with open(err_path, "w") as err:
        # Ctrl-C as a user's terminal delivers it: a shell that started the
        # tests in the background (`cmd &`) ignores SIGINT, and a child that
        # inherits that never sees it.
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=err,
                                text=True, stdin=subprocess.DEVNULL,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        deadline = time.monotonic() + 200
        while case.interrupt_after not in err_path.read_text() and time.monotonic() < deadline \
                and proc.poll() is None:
            time.sleep(0.2)
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=300)  # a loaded machine exits slowly
        except subprocess.TimeoutExpired:
            proc.kill()  # no orphan left training after a failed case
            proc.communicate()
            raise
    return proc.returncode, out, err_path.read_text(), time.perf_counter() - start


def _run_forked(case: Case, tmp: Path, env: dict, *, tag: str = "") -> tuple:
    argv = [a.replace("{tmp}", str(tmp)) for a in case.argv]
    out_path, err_path = tmp / f"{case.id}{tag}.stdout", tmp / f"{case.id}{tag}.stderr"
    start = time.perf_counter()
    code = run_cli(argv, cwd=ROOT, env=env, out_path=out_path, err_path=err_path,
                   interrupt_after=case.interrupt_after)
    return code, out_path.read_text(), err_path.read_text(), time.perf_counter() - start


def _run(case: Case, tmp: Path, env: dict) -> tuple:
    if case.id in REAL_SUBPROCESS:
        return _run_subprocess(case, tmp, env)
    return _run_forked(case, tmp, env)


def _case_env(tmp: Path) -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "DRAKE_OBJATTN_CACHE": str(tmp / "cache"),
            "OMP_NUM_THREADS": "1", "COLUMNS": "200"}


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad_input")
    _write_fixtures(tmp)
    env = _case_env(tmp)
    start = time.perf_counter()
    with ThreadPoolExecutor(WORKERS) as pool:
        futures = {c.id: pool.submit(_run, c, tmp, env) for c in CASES}
        out = {k: f.result() for k, f in futures.items()}
    print(f"\n{len(CASES)} bad-input cases in {time.perf_counter() - start:.1f} s")
    return tmp, out


def test_there_are_enough_cases_and_ids_are_unique():
    assert len(CASES) >= 60
    assert len({c.id for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case, results):
    tmp, out = results
    code, stdout, stderr, _ = out[case.id]
    shown = f"exit {code}\nstdout:\n{stdout[-2000:]}\nstderr:\n{stderr[-3000:]}"
    assert "Traceback" not in stderr + stdout, shown
    assert code == case.code, shown
    if case.code != 0:
        assert re.search(case.match, stderr), f"expected /{case.match}/ in\n{shown}"
        lines = [ln for ln in stderr.replace("\r", "\n").splitlines() if "error:" in ln
                 or "interrupted:" in ln]
        assert len(lines) == 1, shown  # one line, naming the key or file
    if case.check is not None:
        case.check(tmp, stdout, stderr)


def test_debug_shows_the_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "drake_objattn.cli", "robot-info", "--debug",
                           "--scenario_text", "camera: {fps: 0}"], cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True)
    assert proc.returncode == 1 and "Traceback" in proc.stderr and "camera.fps" in proc.stderr


def test_forked_runs_match_real_subprocesses(results):
    """The forked runner is faithful: the cases run as real subprocesses give
    the same exit code and the same error line when forked."""
    tmp, out = results
    cases = {c.id: c for c in CASES}
    for case_id in COMPARED:
        code, _, stderr, _ = _run_forked(cases[case_id], tmp, _case_env(tmp), tag=".forked")
        real_code, _, real_stderr, _ = out[case_id]

        def error_line(text):
            return [ln for ln in text.replace("\r", "\n").splitlines()
                    if "error:" in ln or "interrupted:" in ln]

        assert (code, error_line(stderr)) == (real_code, error_line(real_stderr)), case_id
