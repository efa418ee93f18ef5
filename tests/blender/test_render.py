"""A real Cycles render (CPU, tiny) shows the mannequin against the background."""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")


def test_cycles_render_shows_the_person(scene, tmp_path):
    from ergoreach.addon import convert

    bpy.ops.ergoreach.add_mannequin()
    obj = bpy.context.object
    convert.set_angles(obj, np.radians([0, 0, 10, 60, -20, 0, 45]))
    cam_data = bpy.data.cameras.new("Cam")
    cam = bpy.data.objects.new("Cam", cam_data)
    scene.collection.objects.link(cam)
    cam.location = (-2.2, -2.6, 1.2)  # in front of the mannequin (it faces -Y), to its right
    direction = np.array([0.0, 0.0, 0.75]) - np.array(cam.location)
    cam.rotation_euler = convert.vector(direction).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (math.radians(40), 0, math.radians(30))
    scene.collection.objects.link(sun)
    r = scene.render
    r.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 4
    r.resolution_x, r.resolution_y, r.resolution_percentage = 96, 96, 100
    r.film_transparent = True
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGBA"
    out = tmp_path / "mannequin.png"
    r.filepath = str(out)
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(out))
    px = np.array(img.pixels[:]).reshape(img.size[1], img.size[0], 4)
    covered = px[..., 3] > 0.5
    # the person covers a real part of the frame, but not all of it
    assert 0.03 < covered.mean() < 0.8, covered.mean()
    # and is lit: not black where covered
    assert px[covered][:, :3].mean() > 0.05
