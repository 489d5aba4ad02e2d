"""tandem's models and datasets from Python, with numpy.

    import tandem
    b = tandem.load_model("tandem-run/models/boundary.tndm", setup="kinematics/dual-iiwa.toml")
    b.gamma_at_q(q_left, q_right)        # Gamma at joint values; b.gradient_q(...) dGamma/dq
    b.gamma(features)                    # Gamma at feature vectors, (36,) or (n, 36)
    ds = tandem.load_dataset("tandem-run/datasets/sca-test")
    ds.features, ds.labels, ds.meta

Models are evaluated by the Rust runtime crate (tandem-runtime), the code a controller
links and the `tandem` CLI runs, so the values are the same to the bit. Datasets are
read here with numpy (they are .npy files and a meta.json). See python/README.md.
"""

from ._dataset import ScaDataset, WorkspaceDataset, load_dataset
from ._native import Boundary, LpvDs, Workspace, __version__, load_model

__all__ = [
    "Boundary",
    "LpvDs",
    "ScaDataset",
    "Workspace",
    "WorkspaceDataset",
    "__version__",
    "load_dataset",
    "load_model",
]
