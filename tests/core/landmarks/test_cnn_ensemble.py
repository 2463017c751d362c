"""The corner network's ensembles (core.landmarks.cnn, format 2): the offsets of several
networks averaged, the first alone with ``members=1``, and the file that
``core.training.cnn.ensemble`` joins from single networks read back member by member, beside a
format-1 file of one network."""

import json
from pathlib import Path

import numpy as np
import pytest

from core.errors import InvalidInput
from core.io.storage import save_weights
from core.landmarks.cnn import CnnConfig, CnnModel, forward, load_cnn_model, refine_with_cnn

FIXTURE = Path(__file__).parent / "data" / "cnn_reference.npz"

POINTS = np.array([[60, 100], [85, 101], [115, 99], [140, 100], [75, 150], [125, 151],
                   [100, 125]], float)


def fixture_model():
    """The tiny network of the PyTorch fixture (``python -m core.training.cnn
    --reference-fixture``)."""
    a = np.load(FIXTURE)
    k = sum(1 for n in a.files if n.endswith("_weight") and n.startswith("conv"))
    convs = tuple((a[f"conv{i}_weight"], a[f"conv{i}_bias"]) for i in range(k))
    return CnnModel(convs, (a["hidden_weight"], a["hidden_bias"]),
                    (a["out_weight"], a["out_bias"]), 4.0, {}), a


def other_network(model, seed):
    """A network of the fixture's layout with its weights changed at random."""
    rng = np.random.default_rng(seed)
    jitter = lambda a: (a * (1 + 0.5 * rng.normal(size=a.shape))).astype(np.float32)  # noqa
    return CnnModel(tuple((jitter(w), jitter(b)) for w, b in model.convs),
                    tuple(map(jitter, model.hidden)), tuple(map(jitter, model.out)),
                    model.scale, {})


def test_an_ensemble_moves_the_points_by_its_networks_mean_offset():
    first, _ = fixture_model()
    second, third = other_network(first, 1), other_network(first, 2)
    both = CnnModel(first.convs, first.hidden, first.out, first.scale, {}, (second, third))
    grey = np.random.default_rng(3).integers(0, 255, (200, 200)).astype(np.float32)
    config = CnnConfig(blend=1.0)
    singles = [refine_with_cnn(grey, POINTS, m, config).positions - POINTS
               for m in (first, second, third)]
    assert np.abs(singles[0] - singles[1]).max() > 1e-3        # the networks differ
    mean = refine_with_cnn(grey, POINTS, both, config).positions - POINTS
    np.testing.assert_allclose(mean, np.mean(singles, axis=0), atol=1e-5)
    alone = refine_with_cnn(grey, POINTS, both, CnnConfig(blend=1.0, members=1)).positions
    np.testing.assert_allclose(alone - POINTS, singles[0], atol=1e-9)
    two = refine_with_cnn(grey, POINTS, both, CnnConfig(blend=1.0, members=2)).positions
    np.testing.assert_allclose(two - POINTS, np.mean(singles[:2], axis=0), atol=1e-5)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_config_refuses_bad_member_counts(bad):
    with pytest.raises(InvalidInput):
        CnnConfig(members=bad)


def single_file(directory, model, seed, version):
    """A trained-like single network file (format ``version``) of ``model``'s arrays."""
    arrays = {f"conv{i}_{n}": a for i, wb in enumerate(model.convs)
              for n, a in zip(("weight", "bias"), wb)}
    arrays.update(hidden_weight=model.hidden[0], hidden_bias=model.hidden[1],
                  out_weight=model.out[0], out_bias=model.out[1])
    x = np.random.default_rng(seed).normal(size=(3, 40, 40)).astype(np.float32)
    arrays.update(check_inputs=x, check_outputs=forward(model, x))
    meta = {"format_version": version, "data": "test", "command": f"test --seed {seed}",
            "network": {"patch": 40, "convs": len(model.convs), "scale": model.scale},
            "training": {"seed": seed, "epochs": 1}, "metrics": {"training_seconds": 1.0}}
    save_weights("cnn", arrays, meta, directory)
    return directory


def test_joined_file_reads_back_every_member(tmp_path):
    from core.training.cnn import ensemble
    first, _ = fixture_model()
    second = other_network(first, 4)
    dirs = [single_file(tmp_path / "a", first, 0, 1), single_file(tmp_path / "b", second, 1, 2)]
    one = load_cnn_model(str(dirs[0]))                       # format 1: one network
    assert one.others == () and len(one.members) == 1
    ensemble(dirs, tmp_path / "joined", log=lambda s: None)
    meta = json.loads((tmp_path / "joined" / "cnn.json").read_text())
    assert meta["format_version"] == 2 and meta["network"]["members"] == 2
    assert [m["seed"] for m in meta["members"]] == [0, 1] and "--seeds 0,1" in meta["command"]
    model = load_cnn_model(str(tmp_path / "joined"))
    assert len(model.members) == 2
    a = np.load(tmp_path / "joined" / "cnn.npz")
    for net, prefix in zip(model.members, ("", "m1_")):
        np.testing.assert_allclose(forward(net, a[prefix + "check_inputs"]),
                                   a[prefix + "check_outputs"], rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(model.others[0].out[0], second.out[0])
    with pytest.raises(ValueError):                             # an ensemble is not a member
        ensemble([tmp_path / "joined", dirs[0]], tmp_path / "again", log=lambda s: None)


def test_evaluate_scores_each_ensemble_size_against_the_first_network(tmp_path):
    """``core.training.cnn.evaluate`` (``--evaluate``): one row per ensemble size, iteration
    and blend, each paired against the pipeline's points and against the reference setting
    (the first network alone at the default blend), which it scores as zero."""
    from core.training.cnn import ensemble, evaluate
    first, _ = fixture_model()
    dirs = [single_file(tmp_path / "a", first, 0, 1),
            single_file(tmp_path / "b", other_network(first, 5), 1, 1)]
    ensemble(dirs, tmp_path / "joined", log=lambda s: None)
    rng = np.random.default_rng(6)
    cache = tmp_path / "cache.npz"
    np.savez(cache, grey=rng.integers(0, 255, (4, 200, 200)).astype(np.uint8),
             points=POINTS + rng.normal(0, 2, (4, 7, 2)),
             truth=POINTS + rng.normal(0, 2, (4, 7, 2)))
    lines = []
    evaluate(cache, str(tmp_path / "joined"), lines.append, members=(1, None), iterations=(1,),
             blends=(0.5, 1.0))
    assert len(lines) == 1 + 2 * 2 and "2 networks" in lines[0]
    rows = {line.split(":")[0]: line for line in lines[1:]}
    assert set(rows) == {f"members {k} iterations 1 blend {b}" for k in (1, 2) for b in (0.5, 1.0)}
    assert "against the reference +0.00000 se 0.00000" in rows["members 1 iterations 1 blend 0.5"]
    nme = lambda row: float(row.split("NME ")[1].split()[0])  # noqa: E731
    one, two = (rows[f"members {k} iterations 1 blend 0.5"] for k in (1, 2))
    assert nme(two) != nme(one) and "against the reference +0.00000 se 0.00000" not in two
