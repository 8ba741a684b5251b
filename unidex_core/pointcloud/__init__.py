"""Visual alignment and point clouds (SPEC §6): pure functions over numpy arrays.

* :mod:`.mask`: human-hand masks (geometric from keypoints, precomputed files, segmenter hook);
* :mod:`.render`: robot-hand depth z-buffer (numpy triangle rasteriser);
* :mod:`.merge`: z-merge, back-projection, frame change, crop;
* :mod:`.fps`: farthest-point sampling backends (fpsample, numpy, open3d);
* :mod:`.pipeline`: :func:`scene_point_cloud`, the whole chain for one frame (:func:`align_frame`, the
  z-merge it shares with the image);
* :mod:`.image`: :func:`aligned_image`, the shaded, square colour image of the same merge.

Only numpy is imported here; fpsample / open3d / Pillow load inside the functions that use them.
See docs/pointcloud.md.
"""

from unidex_core.pointcloud.fps import available_fps_backends, farthest_point_indices, farthest_point_sample
from unidex_core.pointcloud.image import aligned_image, square_intrinsics, to_square
from unidex_core.pointcloud.mask import hand_mask_from_keypoints, human_hand_mask, load_mask_file
from unidex_core.pointcloud.merge import backproject, box_gl_to_cv, crop_box, merge_depth, transform
from unidex_core.pointcloud.pipeline import align_frame, points_from_aligned, robot_depth_image, scene_point_cloud
from unidex_core.pointcloud.render import concat_meshes, render_depth

__all__ = [
    "align_frame",
    "aligned_image",
    "available_fps_backends",
    "backproject",
    "box_gl_to_cv",
    "concat_meshes",
    "crop_box",
    "farthest_point_indices",
    "farthest_point_sample",
    "hand_mask_from_keypoints",
    "human_hand_mask",
    "load_mask_file",
    "merge_depth",
    "points_from_aligned",
    "render_depth",
    "robot_depth_image",
    "scene_point_cloud",
    "square_intrinsics",
    "to_square",
    "transform",
]
