"""Every private part of mjviser 0.0.14 the lab uses, in one place.

``ViserMujocoScene`` has no public list of its moving meshes and no teardown; the lab needs the
first to make the robot draggable and the second to rebuild the scene for a new model. Each is
one function here, so that an mjviser upgrade changes this module only;
``tests/lab/test_dependency_adapters.py`` checks every attribute named here.
"""

from __future__ import annotations

from typing import Any

from mjviser import ViserMujocoScene

PINNED_VERSION = "0.0.14"

# Private attributes of a ViserMujocoScene used below, for the test to check.
SCENE_ATTRIBUTES = (
    "_mesh_groups",
    "_fixed_geom_handles",
    "_fixed_site_handles",
    "_decor_handles",
    "_clear_hull_handles",
)


# What a mesh group offers: its batched mesh handle, the bodies it draws, their mocap ids.
GROUP_ATTRIBUTES = ("handle", "body_ids", "mocap_ids")


def mesh_groups(scene: ViserMujocoScene) -> list[Any]:
    """The scene's moving mesh groups (one per merged body shape), with :data:`GROUP_ATTRIBUTES`."""
    return list(scene._mesh_groups)


def moving_meshes(scene: ViserMujocoScene) -> list[Any]:
    """The batched mesh handles of the scene's moving bodies (one per merged body shape)."""
    return [group.handle for group in mesh_groups(scene)]


def dispose(scene: ViserMujocoScene) -> None:
    """Remove every handle the scene created."""
    for handle in moving_meshes(scene):
        handle.remove()
    for handles in (
        scene._fixed_geom_handles,
        scene._fixed_site_handles,
        scene.site_handles_by_group,
        scene._decor_handles,
    ):
        for h in handles.values():
            h.remove()
    scene._clear_hull_handles()
    scene.fixed_bodies_frame.remove()
