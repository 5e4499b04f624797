"""EstimateRequests from BOP datasets (https://bop.felk.cvut.cz/datasets).

Layout: DATASET/[SPLIT/]SCENE/ with scene_camera.json, scene_gt.json (optional),
depth/IIIIII.png and rgb/IIIIII.png|jpg; SCENE and IIIIII are zero-padded to 6 digits.
DATASET is a BOP root (split folders; "test" is taken when present, else the only one) or one
split folder. Units:
- scene_camera.json cam_K: 3x3 row-major intrinsics, pixels.
- depth PNGs: 16-bit, value * depth_scale = millimetres, so metres_per_unit = depth_scale * 0.001.
- scene_gt.json cam_R_m2c (3x3 row-major) and cam_t_m2c (millimetres), object-to-camera;
  ground_truth() returns the translation in metres.
- scene_camera.json cam_R_w2c / cam_t_w2c (millimetres), world-to-camera, when the set has
  them: frame_request() sends their inverse as Frame.camera_to_world (metres), for fusing
  streams (EstimateRequest.fuse).
The image files are sent as they are (DEPTH_ENCODING_PNG16, COLOR_ENCODING_PNG / JPEG); the
server decodes them.
"""
import collections
import json
import os
import struct

from . import _stubs

GroundTruth = collections.namedtuple("GroundTruth", "object_id rotation translation_m")
GroundTruth.__doc__ = """One annotated instance: obj_id, rotation (9 values, row-major,
object-to-camera) and translation_m (x, y, z in metres, camera frame)."""

_PNG = b"\x89PNG\r\n\x1a\n"
_JPEG = b"\xff\xd8\xff"


def _json(path):
    with open(path) as f:
        return json.load(f)


def _is_scene(path):
    return os.path.isfile(os.path.join(path, "scene_camera.json"))


def _has_scenes(path):
    return os.path.isdir(path) and any(_is_scene(os.path.join(path, e)) for e in os.listdir(path))


def split_dir(dataset_dir, split=None):
    """The folder holding the scene folders: DATASET/SPLIT, or DATASET itself when it is a split."""
    if split:
        d = os.path.join(dataset_dir, split)
        if not _has_scenes(d):
            raise FileNotFoundError(f"split '{split}' with scene folders not found in {dataset_dir}")
        return d
    if not os.path.isdir(dataset_dir):
        raise FileNotFoundError(f"dataset folder not found: {dataset_dir}")
    if _has_scenes(dataset_dir):
        return dataset_dir
    splits = [e for e in sorted(os.listdir(dataset_dir)) if _has_scenes(os.path.join(dataset_dir, e))]
    if "test" in splits or len(splits) == 1:
        return os.path.join(dataset_dir, "test" if "test" in splits else splits[0])
    raise FileNotFoundError(f"{dataset_dir}: no BOP scene folders (with scene_camera.json) found"
                            if not splits else
                            f"{dataset_dir}: several splits {splits} and none named 'test'; pick one")


def _scene_dir(dataset_dir, scene_id, split):
    d = os.path.join(split_dir(dataset_dir, split), f"{scene_id:06d}")
    if not _is_scene(d):
        raise FileNotFoundError(f"scene {scene_id} not found ({d}/scene_camera.json)")
    return d


def frames(dataset_dir, split=None):
    """Every (scene_id, image_id) of the split, sorted."""
    root = split_dir(dataset_dir, split)
    out = []
    for name in os.listdir(root):
        if name.isdigit() and _is_scene(os.path.join(root, name)):
            cam = _json(os.path.join(root, name, "scene_camera.json"))
            out += [(int(name), int(im)) for im in cam]
    return sorted(out)


def _image(folder, image_id, extensions):
    for ext in extensions:
        path = os.path.join(folder, f"{image_id:06d}{ext}")
        if os.path.isfile(path):
            with open(path, "rb") as f:
                return path, f.read()
    return None, None


def frame_request(dataset_dir, scene_id, image_id, *, split=None, color=True, frame_id=None,
                  **options):
    """EstimateRequest for one BOP frame.

    Args:
      dataset_dir: BOP root or split folder.
      scene_id, image_id: BOP ids (ints).
      split: split folder of a root; None = "test" when present, else the only split.
      color: also send rgb/IIIIII.png|jpg when present (registered to the depth image).
      frame_id: Frame.frame_id, echoed in the response; default "SSSSSS/IIIIII".
      options: further EstimateRequest fields (object_ids, score_threshold, pipeline,
        registration, seed, ...).
    Width and height come from the depth PNG (the file is authoritative, as in the C++ reader).
    Raises FileNotFoundError / ValueError for a missing frame or an unusable depth image.
    """
    pb, _ = _stubs.load()
    scene = _scene_dir(dataset_dir, scene_id, split)
    cam = _json(os.path.join(scene, "scene_camera.json")).get(str(image_id))
    if cam is None:
        raise FileNotFoundError(f"image {image_id} not in {scene}/scene_camera.json")
    depth_path, depth = _image(os.path.join(scene, "depth"), image_id, (".png",))
    if depth is None:
        raise FileNotFoundError(f"no depth image {image_id:06d}.png in {scene}/depth")
    if depth[:8] != _PNG or depth[12:16] != b"IHDR":
        raise ValueError(f"{depth_path}: not a PNG")
    width, height, bit_depth, colour_type = struct.unpack(">IIBB", depth[16:26])
    if (bit_depth, colour_type) != (16, 0):
        raise ValueError(f"{depth_path}: depth must be a 16-bit single-channel PNG, got "
                         f"{bit_depth}-bit colour type {colour_type}")
    req = pb.EstimateRequest(**options)
    f = req.frame
    f.frame_id = frame_id if frame_id is not None else f"{scene_id:06d}/{image_id:06d}"
    K = cam.get("cam_K")
    if not isinstance(K, list) or len(K) != 9:
        raise ValueError(f"{scene}/scene_camera.json: image {image_id} needs cam_K with 9 numbers")
    f.depth_intrinsics.fx, f.depth_intrinsics.fy = K[0], K[4]
    f.depth_intrinsics.cx, f.depth_intrinsics.cy = K[2], K[5]
    f.depth_intrinsics.width, f.depth_intrinsics.height = width, height
    f.depth.encoding = pb.DepthImage.DEPTH_ENCODING_PNG16
    f.depth.data = depth
    f.depth.metres_per_unit = cam.get("depth_scale", 1.0) * 0.001
    pose = camera_to_world(cam, f"{scene}/scene_camera.json image {image_id}")
    if pose is not None:
        rotation, translation_m = pose
        f.camera_to_world.rotation.extend(rotation)
        f.camera_to_world.translation_m.x, f.camera_to_world.translation_m.y, f.camera_to_world.translation_m.z = \
            translation_m
    if color:
        rgb_path, rgb = _image(os.path.join(scene, "rgb"), image_id, (".png", ".jpg", ".jpeg"))
        if rgb is not None:
            if rgb.startswith(_PNG):
                f.color.encoding = pb.ColorImage.COLOR_ENCODING_PNG
            elif rgb.startswith(_JPEG):
                f.color.encoding = pb.ColorImage.COLOR_ENCODING_JPEG
            else:
                raise ValueError(f"{rgb_path}: neither PNG nor JPEG")
            f.color.data = rgb
    return req


def camera_to_world(cam, where="scene_camera.json"):
    """(rotation 9 values row-major, translation_m 3 values) of the camera in the world, the
    inverse of a scene_camera.json entry's cam_R_w2c / cam_t_w2c (millimetres); None when the
    entry has neither. Raises ValueError for a malformed pair."""
    R, t = cam.get("cam_R_w2c"), cam.get("cam_t_w2c")
    if R is None and t is None:
        return None
    if not isinstance(R, list) or len(R) != 9 or not isinstance(t, list) or len(t) != 3:
        raise ValueError(f"{where}: cam_R_w2c needs 9 and cam_t_w2c 3 numbers")
    # camera-to-world = (R, t)^-1 = (R^T, -R^T t), t in metres.
    Rt = [R[3 * c + r] for r in range(3) for c in range(3)]
    tm = [v * 0.001 for v in t]
    return Rt, [-sum(Rt[3 * r + c] * tm[c] for c in range(3)) for r in range(3)]


def ground_truth(dataset_dir, scene_id, image_id, *, split=None):
    """The frame's annotated instances (list of GroundTruth, metres); [] without scene_gt.json."""
    path = os.path.join(_scene_dir(dataset_dir, scene_id, split), "scene_gt.json")
    if not os.path.isfile(path):
        return []
    return [GroundTruth(g["obj_id"], list(g["cam_R_m2c"]), [v * 0.001 for v in g["cam_t_m2c"]])
            for g in _json(path).get(str(image_id), [])]
