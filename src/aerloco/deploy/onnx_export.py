"""ONNX export of a trained actor: `policy.onnx` (raw observations in, actions out) plus `policy.json`.

The graph is built node by node with `onnx.helper` (no torch): ``obs`` float32 [batch, D] ->
``Sub(mean) -> Div(std + eps)`` -> ``Gemm -> Elu`` per hidden layer -> ``Gemm`` -> ``actions`` float32
[batch, A], batch dynamic.

The normaliser is kept as explicit Sub/Div nodes rather than folded into the first Gemm
(``W' = W / s``, ``b' = b - (mean / s) W``): Sub/Div perform the very float32 operations of
`aerloco.rl.normalizer.normalize` (the denominator ``sqrt(var) + eps`` is precomputed in float32 exactly as
JAX computes it), so only the matmul summation order differs from JAX. Folding reorders the roundings and
puts terms of size |mean| / std (up to 1/eps = 100 on near-constant features) into a bias that cancels
against ``x W'``; on a 64-32 actor with a gravity-like near-constant feature we measured max |onnx - jax|
~1.5e-6 folded against ~2e-7 with Sub/Div. Two elementwise ops on 48 numbers cost nothing at deployment.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from aerloco.deploy.manifest import (
    MANIFEST_FILE,
    ONNX_FILE,
    ONNX_INPUT,
    ONNX_OUTPUT,
    manifest_from_training,
    save_manifest,
)

if TYPE_CHECKING:
    from aerloco.policy import Policy

ONNX_OPSET = 17
# IR version 8 is the one that goes with opset 17; a newer IR would shut out older runtimes for nothing.
ONNX_IR_VERSION = 8
NORMALIZATION_SUBDIV = "in graph: (obs - mean) / (sqrt(var) + eps) as Sub/Div nodes"
NORMALIZATION_NONE = "none (trained without an observation normaliser)"


def normalizer_constants(obs_norm) -> tuple[np.ndarray, np.ndarray] | None:
    """(mean [D], denominator [D]) float32 of a `NormalizerState`, or None without a normaliser.

    The denominator is ``sqrt(var) + eps`` evaluated in float32, the same rounding as `normalize` in JAX.
    """
    if obs_norm is None:
        return None
    from aerloco.rl.normalizer import NORMALIZER_EPS

    mean = np.asarray(obs_norm.mean, np.float32)
    denominator = np.sqrt(np.asarray(obs_norm.var, np.float32)) + np.float32(NORMALIZER_EPS)
    return mean, denominator.astype(np.float32)


def actor_graph_model(
    layers: Sequence[dict[str, np.ndarray]],
    normalizer: tuple[np.ndarray, np.ndarray] | None,
    metadata: dict[str, str] | None = None,
):
    """ONNX `ModelProto` of the actor MLP.

    Args:
        layers: the params' "actor" list, ``w`` [in, out] and ``b`` [out] each; ELU after all but the last.
        normalizer: (mean [in], denominator [in]) from `normalizer_constants`, or None.
        metadata: string key/values stored as the model's metadata_props.
    """
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    ws = [np.asarray(layer["w"], np.float32) for layer in layers]
    bs = [np.asarray(layer["b"], np.float32) for layer in layers]
    obs_size, action_size = ws[0].shape[0], ws[-1].shape[1]
    nodes, inits = [], []
    x = ONNX_INPUT
    if normalizer is not None:
        mean, denominator = normalizer
        inits += [numpy_helper.from_array(mean, "obs_mean"), numpy_helper.from_array(denominator, "obs_std")]
        nodes += [
            helper.make_node("Sub", [x, "obs_mean"], ["obs_centered"], name="normalize_sub"),
            helper.make_node("Div", ["obs_centered", "obs_std"], ["obs_normalized"], name="normalize_div"),
        ]
        x = "obs_normalized"
    last = len(ws) - 1
    for i, (w, b) in enumerate(zip(ws, bs, strict=True)):
        inits += [numpy_helper.from_array(w, f"actor_{i}_w"), numpy_helper.from_array(b, f"actor_{i}_b")]
        out = ONNX_OUTPUT if i == last else f"actor_{i}_linear"
        # Gemm with transB=0 takes w in our [in, out] layout as is; the bias row broadcasts over the batch.
        nodes.append(
            helper.make_node("Gemm", [x, f"actor_{i}_w", f"actor_{i}_b"], [out], name=f"actor_{i}_gemm")
        )
        if i != last:
            nodes.append(helper.make_node("Elu", [out], [f"actor_{i}_elu"], alpha=1.0, name=f"actor_{i}_elu"))
            out = f"actor_{i}_elu"
        x = out
    graph = helper.make_graph(
        nodes,
        "aerloco_actor",
        [helper.make_tensor_value_info(ONNX_INPUT, TensorProto.FLOAT, ["batch", obs_size])],
        [helper.make_tensor_value_info(ONNX_OUTPUT, TensorProto.FLOAT, ["batch", action_size])],
        initializer=inits,
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", ONNX_OPSET)],
        ir_version=ONNX_IR_VERSION,
        producer_name="aerloco",
        doc_string="aerloco locomotion actor: raw observations -> actions; see policy.json",
    )
    if metadata:
        helper.set_model_props(model, metadata)
    onnx.checker.check_model(model, full_check=True)
    return model


def export_onnx(policy: Policy, out_dir: str | Path) -> tuple[Path, Path]:
    """Writes `policy.onnx` and `policy.json` of `policy` into `out_dir`.

    Returns:
        (onnx path, json path).
    """
    import onnx

    from aerloco.robots import ROBOTS, build_model

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = build_model(ROBOTS[policy.cfg.robot], policy.cfg.env.physics)
    normalizer = normalizer_constants(policy.obs_norm)
    how = NORMALIZATION_NONE if normalizer is None else NORMALIZATION_SUBDIV
    manifest = manifest_from_training(policy, robot, normalization=how, opset=ONNX_OPSET)
    layers = [{k: np.asarray(v) for k, v in layer.items()} for layer in policy.params["actor"]]
    if (
        layers[0]["w"].shape[0] != manifest.observation_size
        or layers[-1]["w"].shape[1] != manifest.num_joints
    ):
        raise ValueError(
            f"actor maps {layers[0]['w'].shape[0]} -> {layers[-1]['w'].shape[1]}, but the robot needs "
            f"{manifest.observation_size} -> {manifest.num_joints}"
        )
    model = actor_graph_model(
        layers,
        normalizer,
        metadata={
            "task": manifest.task,
            "preset": manifest.preset,
            "robot": manifest.robot,
            "manifest": MANIFEST_FILE,
            "normalization": how,
        },
    )
    onnx_path = out / ONNX_FILE
    # Write-then-rename: a crash mid-write must not leave a truncated graph next to a fresh manifest.
    tmp = onnx_path.with_name(onnx_path.name + ".tmp")
    onnx.save_model(model, tmp)
    tmp.replace(onnx_path)
    json_path = save_manifest(manifest, out / MANIFEST_FILE)
    return onnx_path, json_path


def onnx_session(onnx_path: str | Path):
    """A single-threaded CPU onnxruntime session: one small MLP per step gains nothing from threads."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    return ort.InferenceSession(str(onnx_path), options, providers=["CPUExecutionProvider"])


def max_export_error(policy: Policy, onnx_path: str | Path, num_obs: int = 256, seed: int = 0) -> float:
    """Largest |onnxruntime - JAX `policy.act`| over `num_obs` random observations drawn around the
    normaliser's statistics (standard normal without one)."""
    session = onnx_session(onnx_path)
    size = session.get_inputs()[0].shape[1]
    rng = np.random.default_rng(seed)
    obs = rng.standard_normal((num_obs, size))
    if policy.obs_norm is not None:
        obs = np.asarray(policy.obs_norm.mean) + np.sqrt(np.asarray(policy.obs_norm.var)) * obs
    obs = obs.astype(np.float32)
    ours = session.run([ONNX_OUTPUT], {ONNX_INPUT: obs})[0]
    theirs = np.asarray(policy.act(obs))
    return float(np.max(np.abs(ours - theirs)))
