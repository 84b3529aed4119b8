r"""Drawings of a grasp: a 3-D scene (glTF) and a static picture (PNG).

What is drawn, and where
------------------------
Everything is expressed in the **object frame O**, the frame of the mesh and of the contacts.
The hand is placed by ``X_PO`` (4x4), the object's pose in the palm frame P, so palm-frame
geometry ``x_P`` is drawn at ``x_O = inv(X_PO) x_P``. Planar hands (``hand.planar``) are drawn
in 3-D as they are (their chains lie in the palm's x-y plane, z = 0); their ``X_PO`` is still
a 4x4 (embed an SE(2) pose yourself).

- ``object``: the mesh, light grey and semi-transparent.
- ``palm``: the palm capsules and collision shapes (blue-grey), all in one mesh; a hand
  without palm geometry gets a small marker sphere at the palm origin instead.
- ``<finger>.<joint>[j]``: the link capsules, blue-grey, named as
  :func:`planner.hands.collision.capsule_names` (the joint whose moving frame carries them);
  ``<finger>.<joint>``: the link's other collision shapes (boxes, cylinders, ellipsoids,
  convex meshes), in one mesh.
- ``<finger>.tip``: the fingertip spheres (orange), centred on the fingertip frames of
  :func:`planner.hands.kinematics.forward_kinematics`; fingertips of radius 0 (points, pads)
  get a marker of 1% of the hand's reach.
- ``hand/visual/palm[k]``, ``hand/visual/<finger>.<joint>[k]``: the hand's visual meshes
  (``Hand.visuals``, imported from a URDF's ``<visual>`` elements or an MJCF's non-colliding
  geoms), light grey, the k-th of that link, placed by the same forward kinematics as the
  collision geometry; drawn as the file has them (a mesh is not replaced by its hull).

The hand's collision nodes (palm, links, fingertips) are children of the empty node
``hand/collision``, the visual ones of ``hand/visual``, both children of ``hand``: a viewer
shows or hides either group at once.

- ``contact[i]``: the contact points, small red spheres.
- ``cone[i]``: the linearised friction cone at contact i, green and semi-transparent. Its
  apex is at the contact and it opens outwards, on the finger's side: the base centre is at
  ``p_i + h n_i`` (``n_i`` the outward normal, ``h`` the cone height) and the base radius is
  ``h mu_i``, so the half-angle is ``atan(mu_i)``. The lines from the apex through the base
  vertices are the lines of action of the primitive forces
  :func:`planner.contacts.cone_edges` (inscribed, contact frames of
  :func:`planner.contacts.contact_frames`), which push along ``-n_i`` into the object. The
  mesh's vertex 0 is the apex, then the ring of ``cone_edges`` base vertices, then (spatial
  cones) the base centre. Planar hands get the planar cone, a flat triangle in the x-y plane
  with its two exact edges.

How the grasp is taken (:mod:`planner.taking`, drawn when the grasp carries it, see
:func:`taking_overlays`):

- ``pregrasp.<node>``: the hand at its pre-grasp posture (fingers opened off the contacts),
  translucent blue, node names as above with the prefix.
- ``approach``: an arrow (purple) along the palm's approach, from the retreated palm origin
  to the palm origin at the grasp.
- ``force[i]``: the squeeze force of contact i on the object (red arrow from the contact,
  pointing into the object), the largest as long as the cones are high.

Scene geometry is baked in O (every node transform is the identity), coloured with glTF PBR
materials (transparent ones with ``alphaMode`` BLEND), so that :func:`write_scene` gives a GLB
any glTF viewer shows as intended. :func:`render_png` draws the same grasp with matplotlib
(no pyplot, the Agg canvas: headless and without touching the global backend), its collision
geometry and, where the hand has them, its visual meshes as light translucent surfaces
(decimated; artists ``gid`` ``hand/visual/<name>``); :func:`render_grid_png` draws several
grasps side by side, one panel each, with the same code as :func:`render_png`'s first view.

The modules: :mod:`planner.render.geometry` validates the inputs and places the grasp in O
(what both drawings draw, with :data:`COLOURS`), :mod:`planner.render.scene` builds the scene
and writes the GLB, :mod:`planner.render.picture` draws the PNGs. The names of ``__all__``,
the package's public API, are imported here from them.
"""

from __future__ import annotations

from planner.render.geometry import COLOURS
from planner.render.picture import MAX_GRID_PANELS, render_grid_png, render_png
from planner.render.scene import grasp_scene, taking_overlays, write_scene

__all__ = [
    "COLOURS",
    "MAX_GRID_PANELS",
    "grasp_scene",
    "render_grid_png",
    "render_png",
    "taking_overlays",
    "write_scene",
]
