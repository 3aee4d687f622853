"""A plan's scene (msfi_core/plans/scene.py) as ``visualization_msgs/MarkerArray`` for
``plan_markers``: frame ``gcrf``, metres; lines as LINE_STRIP, spheres as SPHERE (scale = diameter),
impulses as ARROW (points tail and head), each target's id as TEXT_VIEW_FACING. A DELETEALL marker
first, so that a new plan replaces the last one in RViz and Foxglove."""
from __future__ import annotations

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from msfi_core.plans.scene import Primitive

FRAME = "gcrf"
LINE_WIDTH_M = 20_000.0          # visible at the scale of an orbit
ARROW_SHAFT_M, ARROW_HEAD_M = 30_000.0, 80_000.0
TEXT_M = 300_000.0


def _point(p) -> Point:
    return Point(x=float(p[0]) * 1000.0, y=float(p[1]) * 1000.0, z=float(p[2]) * 1000.0)


def _marker(prim: Primitive, stamp) -> Marker:
    m = Marker(header=Header(stamp=stamp, frame_id=FRAME), ns=prim.ns, id=prim.id, action=Marker.ADD)
    m.pose.orientation.w = 1.0
    r, g, b, a = prim.color
    m.color = ColorRGBA(r=r, g=g, b=b, a=a)
    if prim.kind == "line":
        m.type = Marker.LINE_STRIP
        m.scale.x = LINE_WIDTH_M
        m.points = [_point(p) for p in prim.points]
    elif prim.kind == "sphere":
        m.type = Marker.SPHERE
        m.pose.position = _point(prim.points[0])
        m.scale.x = m.scale.y = m.scale.z = 2000.0 * prim.radius_km
    else:
        m.type = Marker.ARROW
        m.points = [_point(prim.points[0]), _point(prim.points[1])]
        m.scale.x, m.scale.y, m.scale.z = ARROW_SHAFT_M, ARROW_HEAD_M, ARROW_HEAD_M
    return m


def scene_markers(scene: list[Primitive], stamp, prefix: str = "", clear: bool = True) -> MarkerArray:
    """The scene's markers, a DELETEALL first (clear); prefix goes before every namespace (a
    campaign's servicers after the first: "servicer-2/trajectory", ...)."""
    out = MarkerArray()
    if clear:
        out.markers.append(Marker(header=Header(stamp=stamp, frame_id=FRAME), action=Marker.DELETEALL))
    for prim in scene:
        m = _marker(prim, stamp)
        m.ns = prefix + prim.ns
        out.markers.append(m)
        if prim.ns == "target" and prim.label:
            text = Marker(header=Header(stamp=stamp, frame_id=FRAME), ns=prefix + "target_label", id=prim.id,
                          type=Marker.TEXT_VIEW_FACING, action=Marker.ADD, text=prim.label)
            text.pose.position = _point(prim.points[0])
            text.pose.position.z += 2.0 * TEXT_M
            text.pose.orientation.w = 1.0
            text.scale.z = TEXT_M
            text.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
            out.markers.append(text)
    return out
