#!/usr/bin/python3
"""The offline tools end to end through their command lines, on tiny sizes: scenepose-synth
objects / scenes (every preset) / views, scenepose-train, scenepose-eval (JSON, CSV,
overlays), and their refusal of bad arguments."""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

ARGS = None
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "server"))
from loopback import scaled  # noqa: E402  (waits scale in a sanitizer build)


def tool(name, *args, check=True):
    r = subprocess.run([os.path.join(ARGS.bin_dir, name), "--log-level", "warn", *args],
                       capture_output=True, text=True, timeout=scaled(600))
    if check and r.returncode != 0:
        raise AssertionError(f"{name} {' '.join(args)} failed ({r.returncode}):\n{r.stderr}")
    return r


def read_json(path):
    with open(path) as f:
        return json.load(f)


class ToolsCliTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.work = tempfile.mkdtemp(prefix="scenepose_tools_")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.work, ignore_errors=True)

    def test_objects_sets(self):
        for s, n in (("ln66", 2), ("jhuscene", 10), ("demo", 4)):
            out = f"{self.work}/objects_{s}"
            tool("scenepose-synth", "objects", "--set", s, "--out", out)
            info = read_json(f"{out}/models_info.json")
            names = read_json(f"{out}/objects.json")
            self.assertEqual(len(info), n, s)
            self.assertEqual(set(info), set(names))
            for k, e in info.items():
                self.assertTrue(os.path.exists(f"{out}/obj_{int(k):06d}.ply"))
                self.assertGreater(e["diameter"], 10.0, "diameters are millimetres")
        self.assertIn("symmetries_discrete", read_json(f"{self.work}/objects_ln66/models_info.json")["2"])
        self.assertNotEqual(tool("scenepose-synth", "objects", "--set", "toys", "--out", self.work, check=False).returncode, 0)

    def test_every_preset_writes_a_bop_dataset(self):
        for preset in ("table", "ln66", "jhuscene", "textured"):
            out = f"{self.work}/ds_{preset}"
            tool("scenepose-synth", "scenes", "--preset", preset, "--objects", "procedural", "--out", out,
                 "--scenes", "1", "--frames", "1", "--seed", "3")
            scene = f"{out}/test/000001"
            for f in ("scene_camera.json", "scene_gt.json", "scene_gt_info.json", "scene_info.json",
                      "rgb/000000.png", "depth/000000.png", "labels/000000.png"):
                self.assertTrue(os.path.exists(f"{scene}/{f}"), f"{preset}: {f}")
            gt = read_json(f"{scene}/scene_gt.json")["0"]
            info = read_json(f"{scene}/scene_gt_info.json")["0"]
            self.assertEqual(len(gt), len(info))
            self.assertGreater(len(gt), 0, preset)
            for i, e in enumerate(info):
                self.assertTrue(0.0 <= e["visib_fract"] <= 1.0)
                self.assertTrue(os.path.exists(f"{scene}/mask_visib/000000_{i:06d}.png"))
            self.assertEqual(read_json(f"{scene}/scene_info.json")["preset"], preset)
        # jhuscene also writes one object-free sequence per environment.
        bg = f"{self.work}/ds_jhuscene/background"
        self.assertEqual(len(os.listdir(bg)), 5)
        envs = {read_json(f"{bg}/{d}/scene_info.json")["environment"] for d in os.listdir(bg)}
        self.assertEqual(envs, {"office_desk", "lab_table", "robot_platform", "inside_box", "shelf"})
        self.assertEqual(read_json(f"{bg}/000001/scene_gt.json")["0"], [])

    def test_scenes_with_decoys(self):
        """--decoys N adds look-alikes that no ground truth names: the same objects are placed (they
        come first), the frame shows more; bad counts and tilts are refused."""
        def synth(out, *extra, check=True):
            return tool("scenepose-synth", "scenes", "--preset", "textured", "--objects", "procedural",
                        "--out", out, "--scenes", "1", "--frames", "1", "--seed", "4", *extra, check=check)
        plain, decoyed = f"{self.work}/plain", f"{self.work}/decoyed"
        synth(plain)
        synth(decoyed, "--decoys", "3")
        gt = lambda d: [(g["obj_id"]) for g in read_json(f"{d}/test/000001/scene_gt.json")["0"]]
        self.assertEqual(sorted(gt(decoyed)), sorted(gt(plain)))
        self.assertNotEqual(open(f"{decoyed}/test/000001/rgb/000000.png", "rb").read(),
                            open(f"{plain}/test/000001/rgb/000000.png", "rb").read())
        self.assertNotEqual(synth(f"{self.work}/bad1", "--decoys", "-1", check=False).returncode, 0)
        self.assertNotEqual(synth(f"{self.work}/bad2", "--max-tilt-deg", "91", check=False).returncode, 0)

    def test_jhuscene_background_scenes_are_layouts_of_each_environment(self):
        """--background-scenes N: N object-free sequences per environment, each its own layout; the
        first of each is the one a single sequence writes."""
        def synth(out, *extra):
            tool("scenepose-synth", "scenes", "--preset", "jhuscene", "--objects", "procedural", "--out", out,
                 "--scenes", "1", "--frames", "1", "--seed", "5", *extra)
        one, three = f"{self.work}/bg1", f"{self.work}/bg3"
        synth(one)
        synth(three, "--background-scenes", "3")
        bg = f"{three}/background"
        self.assertEqual(len(os.listdir(bg)), 15)
        envs = [read_json(f"{bg}/{e * 3 + k + 1:06d}/scene_info.json")["environment"] for e in range(5) for k in range(3)]
        for e in range(5):
            self.assertEqual(len(set(envs[3 * e:3 * e + 3])), 1, envs)
            first = open(f"{one}/background/{e + 1:06d}/depth/000000.png", "rb").read()
            self.assertEqual(open(f"{bg}/{3 * e + 1:06d}/depth/000000.png", "rb").read(), first)
            self.assertNotEqual(open(f"{bg}/{3 * e + 2:06d}/depth/000000.png", "rb").read(), first)
        self.assertEqual(len(set(envs)), 5)
        self.assertNotEqual(tool("scenepose-synth", "scenes", "--preset", "jhuscene", "--objects", "procedural",
                                 "--out", f"{self.work}/bg0", "--background-scenes", "0", check=False).returncode, 0)

    def test_scenes_from_a_folder_of_real_models(self):
        """--objects takes any folder of PLY/PCD models in metres (the JHU lab's models)."""
        jhu = os.path.join(ARGS.shared_data, "jhu_objects")
        if not os.path.isdir(jhu):
            self.skipTest("../shared/data is absent")
        out = f"{self.work}/ds_jhu"
        tool("scenepose-synth", "scenes", "--preset", "table", "--objects", jhu, "--out", out,
             "--scenes", "1", "--frames", "1", "--seed", "2")
        names = read_json(f"{out}/models/objects.json")
        self.assertEqual(sorted(names.values()),
                         ["drill", "link_uniform", "mallet_ball_pein", "node_uniform", "old_hammer", "sander"])
        self.assertGreater(len(read_json(f"{out}/test/000001/scene_gt.json")["0"]), 0)

    def test_views(self):
        out = f"{self.work}/views"
        tool("scenepose-synth", "views", "--objects", "procedural:ln66", "--out", out,
             "--azimuths", "2", "--random-views", "1", "--background-views", "1")
        gt = read_json(f"{out}/train/000001/scene_gt.json")
        self.assertEqual(len(gt), 3 * 2 + 1)
        self.assertEqual(len(os.listdir(f"{out}/background")), 7)  # table, the five JHUScene ones, cluttered_desk

    def test_textured_training_refuses_views_of_one_resting_orientation(self):
        objects, views = f"{self.work}/one_box", f"{self.work}/one_box_views"
        tool("scenepose-synth", "objects", "--set", "textured", "--out", f"{self.work}/textured_set")
        os.makedirs(objects)
        shutil.copy(f"{self.work}/textured_set/obj_000014.ply", f"{objects}/tea_box.ply")
        tool("scenepose-synth", "views", "--objects", objects, "--units", "mm", "--out", views, "--azimuths", "2",
             "--random-views", "0", "--background-views", "0")
        self.assertEqual(read_json(f"{views}/train/000001/scene_info.json")["all_orientations"], "false")
        refused = tool("scenepose-train", "--pipeline", "textured", "--objects", objects, "--units", "mm",
                       "--views", views, "--out", f"{self.work}/refused", "--no-calibration", check=False)
        self.assertNotEqual(refused.returncode, 0)
        self.assertIn("--all-orientations", refused.stderr)
        tool("scenepose-train", "--pipeline", "textured", "--objects", objects, "--units", "mm", "--views", views,
             "--out", f"{self.work}/allowed", "--no-calibration", "--allow-partial-views")

    def test_train_and_eval(self):
        ds = f"{self.work}/eval_ds"
        bundle = f"{self.work}/eval_bundle"
        tool("scenepose-synth", "scenes", "--preset", "ln66", "--objects", "procedural", "--out", ds,
             "--scenes", "1", "--frames", "2", "--seed", "4")
        # A small score calibration (2 validation scenes of 2 frames per preset).
        tool("scenepose-train", "--objects", "procedural:ln66", "--out", bundle, "--validation-scenes", "2",
             "--validation-frames", "2", "--validation-holdout-scenes", "1")
        manifest = read_json(f"{bundle}/manifest.json")
        self.assertEqual(len(manifest["objects"]), 2)
        self.assertEqual(manifest["verification"]["default_mode"], "global")
        self.assertIn("baseline", manifest["verification"]["calibration"])
        self.assertEqual(manifest["verification"]["validation"]["baseline"]["frames"], 8)
        self.assertEqual(manifest["verification"]["validation"]["baseline"]["held_out"]["frames"], 4)
        r = tool("scenepose-eval", "--dataset", ds, "--models", bundle, "--trials", "2",
                 "--json", f"{self.work}/r.json", "--csv", f"{self.work}/r.csv", "--overlays", f"{self.work}/ov",
                 "--reliability", f"{self.work}/rel.png", "--candidates-csv", f"{self.work}/cand.csv")
        self.assertIn("calibrated probabilities", r.stdout)
        self.assertIn("expected calibration error", r.stdout)
        self.assertIn("score >= 0.50", r.stdout)
        self.assertIn("candidates before verification", r.stdout)
        self.assertTrue(os.path.getsize(f"{self.work}/rel.png") > 1000)
        with open(f"{self.work}/cand.csv") as f:
            header = f.readline().strip().split(",")
        self.assertEqual(header[:11], ["scene_id", "im_id", "obj_id", "recognizer", "raw_score", "score", "verdict",
                                       "correct", "gt_visib", "R", "t"])
        self.assertIn("feature_edge_support", header)
        self.assertEqual(len(header), len(set(header)), "column names are unique")
        self.assertIn("precision", r.stdout)
        self.assertIn("frame 2/2", r.stderr)  # the progress line
        j = read_json(f"{self.work}/r.json")
        for key in ("pipeline", "segmentation", "registration", "frames", "gt_instances", "trials",
                    "precision", "recall", "f1", "add_recall", "ms_per_frame", "stages_ms", "per_object"):
            self.assertIn(key, j)
        self.assertEqual((j["frames"], j["trials"]), (2, 2))
        self.assertEqual(set(j["precision"]), {"mean", "std"})
        self.assertEqual(j["verification"], "global")
        self.assertTrue(j["calibration"]["calibrated"])
        self.assertEqual(len(j["calibration"]["bins"]), 10)
        self.assertEqual(j["operating_point"]["score_threshold"], 0.5)
        # Raw recogniser output, the papers' pipelines as published.
        raw = tool("scenepose-eval", "--dataset", ds, "--models", bundle, "--verification", "none",
                   "--json", f"{self.work}/raw.json")
        self.assertIn("raw (not calibrated)", raw.stdout)
        self.assertEqual(read_json(f"{self.work}/raw.json")["verification"], "none")
        # BOP's targets hint: the synth wrote the targets file, and every target image is run.
        targets = read_json(f"{ds}/test_targets_bop19.json")
        self.assertTrue(all(set(t) == {"scene_id", "im_id", "obj_id", "inst_count"} for t in targets))
        hinted = tool("scenepose-eval", "--dataset", ds, "--models", bundle, "--targets", "--json", f"{self.work}/t.json")
        self.assertEqual(read_json(f"{self.work}/t.json")["frames"], len({(t["scene_id"], t["im_id"]) for t in targets}))
        self.assertEqual(len(os.listdir(f"{self.work}/ov")), 2)
        with open(f"{self.work}/r.csv") as f:
            self.assertEqual(f.readline().strip(), "scene_id,im_id,obj_id,score,R,t,time")
        # No detection at all (nothing stands 1 mm above the support): precision is undefined,
        # printed "-" as it is per object, not 1.000; and none scores >= 1.
        empty = tool("scenepose-eval", "--dataset", ds, "--models", bundle, "--workspace", "support",
                     "--support-max-height", "0.001", "--operating-threshold", "1")
        rows = {l.split()[0]: l.split() for l in empty.stdout.splitlines() if l.startswith(("overall", "score"))}
        self.assertEqual(rows["overall"][1], "-", empty.stdout)
        self.assertEqual(rows["score"][3], "-", empty.stdout)
        gs = tool("scenepose-eval", "--dataset", ds, "--models", bundle, "--segmentation", "groundtruth")
        self.assertIn("segmentation groundtruth", gs.stdout)
        bad = tool("scenepose-eval", "--dataset", ds, "--models", bundle, "--segmentation", "predicted", check=False)
        self.assertNotEqual(bad.returncode, 0)
        self.assertIn("segmentation 'predicted' is not one of pipeline baseline's", bad.stderr)
        missing = tool("scenepose-eval", "--dataset", f"{self.work}/nowhere", "--models", bundle, check=False)
        self.assertNotEqual(missing.returncode, 0)

    def test_score_poses_on_the_real_lmo_frame(self):
        """A real-data check that needs no recogniser: the default bundle of lmo_frame3's meshes
        (calibrated on rendered Kinect-model frames only) scores the frame's ground-truth poses
        and copies of them moved by 2 cm or turned by 15 degrees."""
        lmo = os.path.join(ARGS.shared_data, "lmo_frame3")
        if not ARGS.shared_data or not os.path.isdir(lmo):
            self.skipTest("../shared/data is absent")
        bundle, out = f"{self.work}/lmo_bundle", f"{self.work}/lmo_scored.csv"
        tool("scenepose-train", "--pipeline", "baseline", "--objects", f"{lmo}/models", "--out", bundle)
        r = tool("scenepose-eval", "--dataset", lmo, "--split", "test", "--models", bundle, "--min-visib", "0.5",
                 "--score-poses", "gt", "--moved", "4", "--turned", "4", "--score-out", out)
        self.assertIn("perturbations scoring below their ground truth", r.stdout)
        with open(out) as f:
            header = f.readline().strip().split(",")
            rows = [dict(zip(header, line.strip().split(","))) for line in f]
        gt = [x for x in rows if x["kind"] == "gt"]
        self.assertEqual(len(gt), 7)  # of the 8 objects, 7 are at least 50 % visible
        self.assertTrue(all(x["calibrated"] == "1" for x in rows))
        self.assertTrue(all(x["correct"] == "1" for x in gt))
        # Measured: 5 of 7 at >= 0.5, the egg box at 0.01 among them (the target is 7: see the README).
        self.assertGreaterEqual(sum(float(x["probability"]) >= 0.5 for x in gt), 5)
        gt_p = {x["obj_id"]: float(x["probability"]) for x in gt}
        moved = [x for x in rows if x["kind"] == "moved"]
        turned = [x for x in rows if x["kind"] == "turned"]
        self.assertEqual((len(moved), len(turned)), (28, 28))
        # No copy moved by 2 cm scores 0.5 (2 of the 28 still count as correct by the criterion:
        # moved along a flat face, 70 % of the surface stays within 1 cm).
        self.assertTrue(all(float(x["probability"]) < 0.5 for x in moved))
        # A turn of 15 degrees leaves a small object's surface within 1 cm (correct by the
        # criterion); of the wrong ones at least 90 % score below 0.5.
        wrong = [x for x in turned if x["correct"] == "0"]
        self.assertGreater(len(wrong), 0)
        self.assertGreaterEqual(sum(float(x["probability"]) < 0.5 for x in wrong), 0.9 * len(wrong))
        below = sum(float(x["probability"]) < gt_p[x["obj_id"]] for x in moved + turned)
        self.assertGreaterEqual(below, 0.9 * len(moved + turned))

    def test_textured_on_the_real_milk_frame(self):
        milk = os.path.join(ARGS.shared_data, "kinect_milk")
        if not ARGS.shared_data or not os.path.isdir(milk):
            self.skipTest("../shared/data is absent")
        frame, views, bundle = f"{self.work}/milk_frame", f"{self.work}/milk_views", f"{self.work}/milk_bundle"
        tool("scenepose-synth", "import-pcd", "--pcd", f"{milk}/milk_cartoon_all_small_clorox.pcd",
             "--model", f"{milk}/milk_color.pcd", "--out", frame)
        gt = read_json(f"{frame}/test/000001/scene_gt.json")
        self.assertEqual(gt["0"][0]["cam_t_m2c"], [0.0, 0.0, 0.0])  # cut out of the frame: identity
        tool("scenepose-synth", "views", "--objects", f"{milk}/milk_color.pcd", "--viewpoints", "sensor",
             "--azimuths", "6", "--background-views", "0", "--out", views)
        self.assertEqual(len(read_json(f"{views}/train/000001/scene_gt.json")), 3 * 6)
        tool("scenepose-train", "--pipeline", "textured", "--objects", f"{milk}/milk_color.pcd",
             "--point-normals", "sensor", "--views", views, "--out", bundle, "--no-calibration")
        manifest = read_json(f"{bundle}/manifest.json")
        self.assertEqual(manifest["default_pipeline"], "textured")
        self.assertEqual(manifest["pipelines"]["textured"]["options"]["plane"]["keep_above_m"], 0.005)
        for reg in ("SORSAC", "RANSAC"):
            tool("scenepose-eval", "--dataset", frame, "--models", bundle, "--registration", reg,
                 "--json", f"{self.work}/milk_{reg}.json")
            j = read_json(f"{self.work}/milk_{reg}.json")
            self.assertEqual((j["pipeline"], j["registration"]), ("textured", reg))
            self.assertEqual(j["recall"]["mean"], 1.0)
            self.assertEqual(j["precision"]["mean"], 1.0)
            self.assertLess(j["fit_error_cm"], 0.5)
        bad = tool("scenepose-eval", "--dataset", frame, "--models", bundle, "--registration", "GO", check=False)
        self.assertNotEqual(bad.returncode, 0)
        self.assertIn("registration 'GO' is not one of pipeline textured's; expected SORSAC, RANSAC", bad.stderr)
        wrong = tool("scenepose-train", "--pipeline", "textured", "--objects", f"{milk}/milk_color.pcd",
                     "--out", f"{self.work}/no_views", check=False)
        self.assertNotEqual(wrong.returncode, 0)
        self.assertIn("--views is required", wrong.stderr)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--bin-dir", required=True)
    parser.add_argument("--shared-data", default="")
    ARGS, rest = parser.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
