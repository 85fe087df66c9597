import numpy as np

from handik.cli.main import main
from handik.sensor.scenarios import POSTURES, keyframe_sequence
from handik.synergy.demonstration import learn_from_postures
from handik.synergy.pca import SynergyModel, principal_angles


def movement(direction, n=120, amplitude=1.0, seed=0):
    """Back and forth along ``direction`` (20,) from the flat hand, with small noise."""
    rng = np.random.default_rng(seed)
    t = amplitude * 0.5 * (1 - np.cos(np.linspace(0, 4 * np.pi, n)))
    return t[:, None] * direction[None, :] + 0.005 * rng.normal(size=(n, 20))


def test_learns_the_demonstrated_directions():
    index_curl = np.zeros(20)
    index_curl[5:8] = [0.6, 0.7, 0.4]  # index MCP, PIP, DIP flexing together
    thumb_opposition = np.zeros(20)
    thumb_opposition[0:4] = [0.7, 0.5, 0.3, 0.2]
    directions = [d / np.linalg.norm(d) for d in (index_curl, thumb_opposition)]
    model = learn_from_postures([movement(directions[0]), movement(directions[1], seed=1)], np.zeros(20))
    assert model.n_components == 2
    angles = np.rad2deg(principal_angles(model.basis, np.column_stack(directions)))
    print("angles between learned and demonstrated synergies (deg):", np.round(angles, 2))
    assert np.all(angles < 2.0)
    # one synergy per demonstration, each close to its movement
    for d in directions:
        assert np.max(np.abs(model.basis.T @ d)) > 0.999


def test_learn_cli_from_rendered_demonstrations(model, tmp_path, capsys):
    """handik learn on two synthetic recordings of single movements recovers their directions."""
    flat = POSTURES["flat"]
    demos = {"index": POSTURES["index-alone"], "pinky": POSTURES["pinky-alone"]}
    paths = []
    for name, target in demos.items():
        theta = keyframe_sequence(model, [(flat, "front", 0, 4), (target, "front", 25, 4), (flat, "front", 25, 4)])
        from handik.io.theta_csv import write_theta_csv

        write_theta_csv(tmp_path / f"{name}.csv", theta)
        assert main(["synth", str(tmp_path / f"{name}.csv"), "--out", str(tmp_path / name)]) == 0
        paths.append(str(tmp_path / name))
    capsys.readouterr()
    assert main(["learn", *paths, "--out", str(tmp_path / "learned.npz"), "--buffer-size", "40"]) == 0
    assert "learned 2 synergies" in capsys.readouterr().out
    learned = SynergyModel.load(tmp_path / "learned.npz")
    assert learned.n_components == 2
    # each learned synergy moves the demonstrated finger: over 90% of its squared norm lies on
    # that finger's four angles (index: 4-7, pinky: 16-19)
    mass = {
        name: (learned.basis[rows] ** 2).sum(axis=0)
        for name, rows in (("index", slice(4, 8)), ("pinky", slice(16, 20)))
    }
    assert sorted([mass["index"].max(), mass["pinky"].max()])[0] > 0.9, mass
    assert np.argmax(mass["index"]) != np.argmax(mass["pinky"])
    # the pinky curl is tracked well enough to learn its direction closely; the index curl,
    # seen end-on from the front, comes out with too much MCP and too little PIP flexion
    pinky = demos["pinky"] / np.linalg.norm(demos["pinky"])
    angle = np.rad2deg(np.arccos(np.max(np.abs(learned.basis.T @ pinky))))
    print(f"pinky synergy {angle:.1f} deg from the demonstrated direction")
    assert angle < 10.0
