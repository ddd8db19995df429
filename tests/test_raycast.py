"""The analytic ray caster against an independent method: sphere tracing of signed distance functions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pybullet_world.raycast import Intrinsics, Scene, planar_directions

# --- independent signed distance functions (numpy), one per primitive kind ---------------------------


def sdf_plane(p, point, normal):
    n = np.asarray(normal) / np.linalg.norm(normal)
    return float(np.dot(p - point, n))


def sdf_sphere(p, c, r):
    return float(np.linalg.norm(p - c) - r)


def sdf_capsule(p, a, b, r):
    ba, pa = b - a, p - a
    h = np.clip(np.dot(pa, ba) / np.dot(ba, ba), 0.0, 1.0)
    return float(np.linalg.norm(pa - h * ba) - r)


def sdf_cylinder(p, a, b, r):
    axis = (b - a) / np.linalg.norm(b - a)
    half = np.linalg.norm(b - a) / 2
    rel = p - (a + b) / 2
    along = np.dot(rel, axis)
    radial = np.linalg.norm(rel - along * axis)
    q = np.array([radial - r, abs(along) - half])
    return float(np.linalg.norm(np.maximum(q, 0.0)) + min(max(q[0], q[1]), 0.0))


def sdf_box(p, c, h, rot):
    q = np.abs(rot.T @ (p - c)) - h
    return float(np.linalg.norm(np.maximum(q, 0.0)) + min(q.max(), 0.0))


def enters(sdf, point, direction):
    """Does the ray pass into the body at `point` (not merely graze an edge or a tangent)?"""
    return sdf(point + 1e-6 * direction) < -1e-9


def sphere_trace(sdf, origin, direction, max_t=40.0):
    """First t with sdf(o + t d) ~ 0 marching from outside; None when inconclusive (grazing rays)."""
    t = 0.0
    for _ in range(4000):
        d = sdf(origin + t * direction)
        if d < 1e-9:
            return t if enters(sdf, origin + t * direction, direction) else None
        t += d
        if t > max_t:
            return math.inf
    return None


def rotation_from(v):
    """A rotation matrix from three angles (ZYX)."""
    a, b, c = v
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rx = np.array([[1, 0, 0], [0, math.cos(c), -math.sin(c)], [0, math.sin(c), math.cos(c)]])
    return rz @ ry @ rx


coord = st.floats(-2.0, 2.0)
vec3 = st.tuples(coord, coord, coord).map(np.array)
radius = st.floats(0.05, 1.0)
angles = st.tuples(*[st.floats(-math.pi, math.pi)] * 3)


def perpendicular(axis, angle):
    """A unit vector perpendicular to `axis` at `angle` around it."""
    axis = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return math.cos(angle) * e1 + math.sin(angle) * np.cross(axis, e1)


@st.composite
def primitive(draw):
    """(name, function adding it to a scene, its SDF, a point on its surface)."""
    kind = draw(st.sampled_from(["plane", "sphere", "capsule", "cylinder", "box"]))
    c = draw(vec3)
    u, w, phi = draw(st.floats(0, 1)), draw(st.floats(-1, 1)), draw(st.floats(-math.pi, math.pi))
    if kind == "plane":
        n = draw(vec3.filter(lambda v: np.linalg.norm(v) > 0.1))
        q = c + 2 * u * perpendicular(n, phi)
        return kind, lambda s: s.add_plane(c, n), lambda p: sdf_plane(p, c, n), q
    if kind == "sphere":
        r = draw(radius)
        z = np.array([0, 0, 1.0])
        q = c + r * (perpendicular(z, phi) * math.sqrt(1 - w * w) + w * z)
        return kind, lambda s: s.add_sphere(c, r), lambda p: sdf_sphere(p, c, r), q
    if kind in ("capsule", "cylinder"):
        b = c + draw(vec3.filter(lambda v: np.linalg.norm(v) > 0.05))
        r = draw(radius)
        part = draw(st.sampled_from(["side", "end a", "end b"]))
        axis = (b - c) / np.linalg.norm(b - c)
        if part == "side":
            q = c + u * (b - c) + r * perpendicular(axis, phi)
        else:
            end, out = (c, -axis) if part == "end a" else (b, axis)
            if kind == "cylinder":  # a point on the cap disc, rim included
                q = end + r * math.sqrt(u) * perpendicular(axis, phi)
            else:  # a point on the end hemisphere
                q = end + r * (abs(w) * out + math.sqrt(1 - w * w) * perpendicular(axis, phi))
        if kind == "capsule":
            return kind, lambda s: s.add_capsule(c, b, r), lambda p: sdf_capsule(p, c, b, r), q
        return kind, lambda s: s.add_cylinder(c, b, r), lambda p: sdf_cylinder(p, c, b, r), q
    h = np.array(draw(st.tuples(radius, radius, radius)))
    rot = rotation_from(draw(angles))
    face = draw(st.integers(0, 5))
    local = np.array([w, 2 * u - 1, math.sin(phi)]) * h
    local[face % 3] = h[face % 3] * (1 if face < 3 else -1)
    q = c + rot @ local
    return kind, lambda s: s.add_box(c, h, rot), lambda p: sdf_box(p, c, h, rot), q


unit = vec3.filter(lambda v: np.linalg.norm(v) > 0.1).map(lambda v: v / np.linalg.norm(v))


@settings(max_examples=400, deadline=None)
@given(primitive(), st.tuples(st.floats(-4, 4), st.floats(-4, 4), st.floats(-4, 4)).map(np.array), unit)
def test_cast_agrees_with_sphere_tracing(prim, origin, direction) -> None:
    kind, add, sdf, _ = prim
    if sdf(origin) < 1e-3:
        return  # origin inside or on the surface: sphere tracing needs an outside start
    scene = Scene()
    add(scene)
    t = scene.cast(origin, direction[None, :])[0]
    if math.isfinite(t):
        assert abs(sdf(origin + t * direction)) < 1e-6, kind  # the hit is on the surface
    expected = sphere_trace(sdf, origin, direction)
    if expected is None:
        return  # grazing: the tracer did not converge, nothing to compare
    if math.isinf(expected):
        assert math.isinf(t) or t > 40.0 - 1e-6, kind
    else:
        assert t == pytest.approx(expected, abs=1e-6), kind


@settings(max_examples=400, deadline=None)
@given(primitive(), st.tuples(st.floats(-4, 4), st.floats(-4, 4), st.floats(-4, 4)).map(np.array))
def test_a_ray_aimed_at_a_surface_point_hits_no_later_than_it(prim, origin) -> None:
    kind, add, sdf, target = prim
    if sdf(origin) < 1e-3 or np.linalg.norm(target - origin) < 1e-3:
        return
    scene = Scene()
    add(scene)
    direction = (target - origin) / np.linalg.norm(target - origin)
    if not enters(sdf, target, direction):
        return  # a tangent or an edge grazed: either answer is right
    t = scene.cast(origin, direction[None, :])[0]
    assert t <= np.linalg.norm(target - origin) + 1e-7, kind


@settings(max_examples=60, deadline=None)
@given(st.lists(primitive(), min_size=1, max_size=6), angles, vec3)
def test_depth_image_equals_per_pixel_casts(prims, cam_angles, cam_pos) -> None:
    """The depth renderer's pixel windows (culling) must never lose a hit the plain caster finds."""
    scene = Scene()
    for _, add, _, _ in prims:
        add(scene)
    rot = rotation_from(cam_angles)
    k = Intrinsics.kinect_v1(40, 30)
    depth = scene.depth_image(rot, cam_pos, k)
    v, u = np.mgrid[0 : k.height, 0 : k.width]
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, float)], axis=-1).reshape(-1, 3)
    expected = scene.cast(cam_pos, rays @ rot.T).reshape(k.height, k.width)
    np.testing.assert_allclose(depth, expected, rtol=1e-9, atol=1e-9)


def test_fronto_parallel_wall_has_constant_depth() -> None:
    scene = Scene()
    scene.add_plane([0.0, 0.0, 2.0], [0.0, 0.0, -1.0])
    depth = scene.depth_image(np.eye(3), [0, 0, 0], Intrinsics.kinect_v1(64, 48))
    np.testing.assert_allclose(depth, 2.0, atol=1e-12)


def test_kinect_v1_field_of_view() -> None:
    k = Intrinsics.kinect_v1(640, 480)
    assert 2 * math.degrees(math.atan(k.cx / k.fx)) == pytest.approx(58.5)
    assert 2 * math.degrees(math.atan(k.cy / k.fy)) == pytest.approx(45.6)


def test_room_seen_from_inside_and_laser_bearings() -> None:
    """A box seen from inside is a room: floor, ceiling and walls at once."""
    scene = Scene()
    scene.add_box([2.5, 3.0, 1.25], [3.5, 3.5, 1.25])
    post = scene.add_cylinder([2.0, 0.5, 0.0], [2.0, 0.5, 2.5], 0.25)
    bearings = np.radians([0.0, 90.0, 180.0, -90.0])
    r = scene.cast([1.0, 0.5, 0.3], planar_directions(bearings))
    np.testing.assert_allclose(r, [0.75, 6.0, 2.0, 1.0], atol=1e-12)
    assert list(scene.hit_ids([1.0, 0.5, 0.3], planar_directions(bearings))) == [post, 0, 0, 0]
    scene.set_cylinder(post, [4.0, 0.5, 0.0], [4.0, 0.5, 2.5], 0.25)
    assert scene.cast([1.0, 0.5, 0.3], planar_directions([0.0]))[0] == pytest.approx(2.75)
    rot90 = rotation_from((math.pi / 2, 0, 0))
    assert scene.cast([1.0, 0.5, 0.3], planar_directions([0.0], rot90))[0] == pytest.approx(6.0)
    assert scene.cast([1.0, 0.5, 0.3], planar_directions([0.0]), max_range=2.0)[0] == math.inf


def test_bad_primitives_are_refused() -> None:
    scene = Scene()
    with pytest.raises(ValueError, match="normal"):
        scene.add_plane([0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="radius"):
        scene.add_sphere([0, 0, 0], -1.0)
    with pytest.raises(ValueError, match="half extents"):
        scene.add_box([0, 0, 0], [1, 0, 1])
    h = scene.add_sphere([0, 0, 0], 1.0)
    with pytest.raises(ValueError, match="kind"):
        scene.set_capsule(h, [0, 0, 0], [1, 0, 0], 0.1)


def test_cylinder_caps_reach_the_rim() -> None:
    scene = Scene()
    scene.add_cylinder([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.5)
    offsets = np.array([0.0, 0.3, 0.49, 0.4999])
    origins = np.stack([offsets, np.zeros(4), np.full(4, 3.0)], axis=1)
    rays = scene.cast(origins, np.tile([0, 0, -1.0], (4, 1)))
    np.testing.assert_allclose(rays, 2.0, atol=1e-12)  # all on the top cap, rim included


@pytest.mark.parametrize("centre", [[0.0, 0.0, 2.0], [0.31, -0.2, 1.5], [-0.4, 0.25, 3.0]])
def test_depth_windows_cover_a_box_facing_the_camera(centre) -> None:
    """An axis-aligned box straight ahead: its bounds project exactly onto its silhouette, so a window
    one pixel too small would lose its edge pixels."""
    scene = Scene()
    scene.add_box(centre, [0.2, 0.15, 0.1])
    k = Intrinsics.kinect_v1(64, 48)
    depth = scene.depth_image(np.eye(3), [0, 0, 0], k)
    v, u = np.mgrid[0 : k.height, 0 : k.width]
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, float)], axis=-1).reshape(-1, 3)
    np.testing.assert_array_equal(depth, scene.cast([0, 0, 0], rays).reshape(k.height, k.width))
    assert np.isfinite(depth).sum() > 20
