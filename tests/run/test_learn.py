"""Learning synergies from recorded demonstrations: ``handik learn`` (paper section 5.3)."""

import numpy as np

from handik.cli.main import main
from handik.io.pose_csv import write_pose_csv
from handik.synergy.pca import SynergyModel
from handik.synthetic.scenarios import POSTURES, keyframe_sequence


def test_learn_cli_from_rendered_demonstrations(model, tmp_path, capsys):
    """handik learn on two synthetic recordings of single movements recovers their directions."""
    flat = POSTURES["flat"]
    demos = {"index": POSTURES["index-alone"], "pinky": POSTURES["pinky-alone"]}
    paths = []
    for name, target in demos.items():
        theta = keyframe_sequence(model, [(flat, "front", 0, 4), (target, "front", 25, 4), (flat, "front", 25, 4)])
        write_pose_csv(tmp_path / f"{name}.csv", theta)
        assert main(["synth", str(tmp_path / f"{name}.csv"), "--out", str(tmp_path / name)]) == 0
        paths.append(str(tmp_path / name))
    capsys.readouterr()
    assert main(["learn", *paths, "--out", str(tmp_path / "learned.npz"), "--buffer-size", "40"]) == 0
    assert "learned 2 synergies" in capsys.readouterr().out
    learned = SynergyModel.load(tmp_path / "learned.npz")
    assert learned.n_components_ == 2
    # each learned synergy moves the demonstrated finger: over 90% of its squared norm lies on
    # that finger's four angles (index: 4-7, pinky: 16-19)
    mass = {
        name: (learned.components_[:, rows] ** 2).sum(axis=1)
        for name, rows in (("index", slice(4, 8)), ("pinky", slice(16, 20)))
    }
    assert sorted([mass["index"].max(), mass["pinky"].max()])[0] > 0.9, mass
    assert np.argmax(mass["index"]) != np.argmax(mass["pinky"])
    # the pinky curl is tracked well enough to learn its direction closely; the index curl,
    # seen end-on from the front, comes out with too much MCP and too little PIP flexion
    pinky = demos["pinky"] / np.linalg.norm(demos["pinky"])
    angle = np.rad2deg(np.arccos(np.max(np.abs(learned.components_ @ pinky))))
    print(f"pinky synergy {angle:.1f} deg from the demonstrated direction")
    assert angle < 10.0
    assert main(["learn", paths[1], "--out", str(tmp_path / "one.npz"), "--buffer-size", "40"]) == 0
    assert f"learned 1 synergy from 1 recording; saved to {tmp_path / 'one.npz'}" in capsys.readouterr().out


def test_learn_adds_to_a_synergy_model_given(model, tmp_path, capsys):
    """``--synergy-model``: the directions learned from a demonstration are added to the model
    given (its directions kept as they are, one new direction on the demonstrated finger), and
    ``evaluate --synergy-model`` tracks in a model given (one with the 6 directions pca-6 needs)."""
    flat, target = POSTURES["flat"], POSTURES["pinky-alone"]
    theta = keyframe_sequence(model, [(flat, "front", 0, 4), (target, "front", 25, 4), (flat, "front", 25, 4)])
    write_pose_csv(tmp_path / "pinky.csv", theta)
    assert main(["synth", str(tmp_path / "pinky.csv"), "--out", str(tmp_path / "pinky")]) == 0
    SynergyModel.default().truncated(2).save(tmp_path / "two.npz")
    args = ["--synergy-model", str(tmp_path / "two.npz"), "--buffer-size", "40", "--initial", "default-mean"]
    assert main(["learn", str(tmp_path / "pinky"), "--out", str(tmp_path / "three.npz"), *args]) == 0
    three = SynergyModel.load(tmp_path / "three.npz")
    two = SynergyModel.default().truncated(2)
    assert three.n_components_ == 3
    # the given directions span the same space as before, the new one lies mostly on the pinky
    overlap = np.linalg.svd(two.components_ @ three.components_.T, compute_uv=False)
    assert np.sum(overlap > 0.999) == 2
    new = three.components_[np.argmin(np.abs(three.components_ @ two.components_.T).max(axis=1))]
    assert (new[16:20] ** 2).sum() > 0.5
    capsys.readouterr()
    SynergyModel.default().truncated(8).save(tmp_path / "eight.npz")
    assert main(["evaluate", "--scenario", "spread", "--step", "8", "--json", "--synergy-model",
                 str(tmp_path / "eight.npz")]) == 0  # fmt: skip
    assert "adaptive-soft-3+3" in capsys.readouterr().out
