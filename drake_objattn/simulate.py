"""Simulating a scenario open loop (zero arm torque) and saving what it saw."""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from drake_objattn.atomic_io import atomic_write


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    duration: float  # simulated seconds
    wall_time: float  # seconds
    rgb: np.ndarray  # (H, W, 3) uint8 head-camera image at the end
    label: np.ndarray  # (H, W) int16 label image at the end
    html_path: Path | None
    image_path: Path | None

    @property
    def realtime_factor(self) -> float:
        return self.duration / max(self.wall_time, 1e-9)


def write_png(path: str | os.PathLike, rgb: np.ndarray) -> Path:
    """Atomic PNG of an (H, W, 3) uint8 RGB image."""
    import cv2

    ok, encoded = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise RuntimeError(f"PNG encoding failed for an image of shape {rgb.shape}")
    return atomic_write(path, encoded.tobytes())


def camera_images(station, diagram_context) -> tuple[np.ndarray, np.ndarray]:
    """(rgb (H, W, 3) uint8, label (H, W) int16) from the exported camera ports."""
    diagram = station.diagram
    rgba = diagram.GetOutputPort("camera.rgb_image").Eval(diagram_context)
    label = diagram.GetOutputPort("camera.label_image").Eval(diagram_context)
    return np.array(rgba.data[..., :3], copy=True), np.array(label.data[..., 0], copy=True)


def render_now(station, diagram_context) -> tuple[np.ndarray, np.ndarray]:
    """Renders the head camera at the context's current state, bypassing the
    sample-and-hold (for a picture of the initial scene)."""
    from drake_objattn.diagram import camera_sensor

    sensor = camera_sensor(station.diagram)
    sensor_context = sensor.GetMyContextFromRoot(diagram_context)
    rgba = sensor.color_image_output_port().Eval(sensor_context)
    label = sensor.label_image_output_port().Eval(sensor_context)
    return np.array(rgba.data[..., :3], copy=True), np.array(label.data[..., 0], copy=True)


def render_depth(station, diagram_context=None) -> np.ndarray:
    """(H, W) float32 depth [m] of the head camera at the default (or given) state."""
    context = diagram_context or station.diagram.CreateDefaultContext()
    from drake_objattn.diagram import camera_sensor

    sensor = camera_sensor(station.diagram)
    image = sensor.depth_image_32F_output_port().Eval(sensor.GetMyContextFromRoot(context))
    return np.array(image.data[..., 0], dtype=np.float32, copy=True)


def simulate_scenario(
    scenario,
    *,
    duration: float | None = None,
    meshcat=None,
    record_path: str | os.PathLike | None = None,
    image_path: str | os.PathLike | None = None,
    progress: bool = False,
) -> SimulationResult:
    """Simulates `scenario` with zero arm torque for `duration` seconds.

    With `record_path`, a Meshcat recording is written there as a
    self-contained HTML replay (a Meshcat is created when none is given).
    With `image_path`, the final head-camera RGB image is written as PNG.
    """
    from pydrake.geometry import Meshcat
    from pydrake.systems.analysis import Simulator

    from drake_objattn.diagram import MakeObjAttnDiagram

    duration = scenario.simulation_duration if duration is None else float(duration)
    if duration < 0:
        raise ValueError(f"duration={duration!r} must be >= 0")
    if record_path is not None and meshcat is None:
        meshcat = Meshcat()
    station = MakeObjAttnDiagram(scenario, meshcat=meshcat)
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    station.diagram.GetInputPort("pr2.actuation").FixValue(context, np.zeros(7))
    if meshcat is not None:
        # Look at the target object (or the table) from the robot's front right, above it.
        from drake_objattn.replay_view import frame_on_object

        frame_on_object(meshcat, station.world)
    if record_path is not None:
        station.meshcat_visualizer.StartRecording(set_transforms_while_recording=True)
    simulator.Initialize()
    start = time.perf_counter()
    steps = max(1, int(np.ceil(duration / 0.1)))
    iterator = range(1, steps + 1)
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc="simulate", unit="x0.1s")
    for k in iterator:
        simulator.AdvanceTo(min(duration, k * 0.1))
    wall = time.perf_counter() - start
    rgb, label = render_now(station, context)
    html = None
    if record_path is not None:
        station.meshcat_visualizer.StopRecording()
        station.meshcat_visualizer.PublishRecording()
        html = atomic_write(record_path, meshcat.StaticHtml())
    image = write_png(image_path, rgb) if image_path is not None else None
    return SimulationResult(duration=duration, wall_time=wall, rgb=rgb, label=label,
                            html_path=html, image_path=image)
