import h5py
import numpy as np
import pytest

from jamflow.cli import main
from jamflow.core.network import build_network
from jamflow.core.state_file import State, write_states
from jamflow.core.table_files import read_csv_meta
from synthetic import soft_packing


@pytest.fixture(scope="module")
def jammed_file(tmp_path_factory):
    st = soft_packing(64, 2, 0.86, seed=1)
    st.attrs.update(jammed=True, jam_strain=2.5, long_enough=True)
    return write_states(tmp_path_factory.mktemp("j") / "jam.h5", {"phi": 0.86, "seed": 1}, state=st), st


def test_prune_cli_writes_table_with_provenance(jammed_file, tmp_path):
    path, st = jammed_file
    out, spec = tmp_path / "P.csv", tmp_path / "S.h5"
    assert main(["prune", str(path), "--out", str(out), "--spectra-out", str(spec), "--spectra-m", "0,25"]) == 0
    table, meta = read_csv_meta(out)
    assert meta["jamflow_version"] and str(path) in meta["inputs"] and "xi0 = 1" in meta["units"]
    assert '"jam_strain": 2.5' in meta["state_attrs"]
    assert table.m.iloc[0] == 0 and bool(table.singular.iloc[0]) and np.isnan(table.p.iloc[0])
    assert (table.omega_min2 <= table.rayleigh_bound * (1 + 1e-10) + 1e-15).all()
    with h5py.File(spec) as h5:
        assert sorted(h5["spectra"].keys()) == ["0", "25"]
        assert h5["spectra/25"].shape == (table.set_index("m").loc[25, "Nc"],)
    assert not list(tmp_path.glob(".*tmp"))
    assert main(["prune", str(tmp_path / "missing.h5"), "--out", str(out)]) == 2


def test_flow_analysis_pressure_from_N_matches_forces(jammed_file, tmp_path):
    # a "flow snapshot" whose forces are -N^-1 gamma on a pruned network: p_N must equal p
    _, st = jammed_file
    keep = np.argsort(st.forces)[40:]
    pairs = st.pairs[np.sort(keep)]
    net = build_network(st.positions, pairs, st.box)
    N = (net.T().T @ net.T()).toarray()
    f = -np.linalg.solve(N, net.gamma)
    assert f.min() < 0 < f.max()  # some pull: the check still holds contact by contact
    sample = State(st.positions, st.radii, st.box, pairs, f, {"p": 1.0})
    path = write_states(tmp_path / "flow.h5", {"phi": 0.86, "seed": 1}, samples=[sample, sample])
    out = tmp_path / "X.csv"
    assert main(["flow-analysis", str(path), "--out", str(out), "--spectra-every", "1",
                 "--spectra-out", str(tmp_path / "XS.h5"), "--force-tol=-1e300"]) == 0
    table, _ = read_csv_meta(out)
    assert len(table) == 2 and table.phi.iloc[0] == 0.86
    assert table.p_N.iloc[0] == pytest.approx(table.p.iloc[0], rel=1e-9)
