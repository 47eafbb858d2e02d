"""Export to and import from Minari, Farama's offline-RL dataset format (optional: ``pip install safeil[minari]``).

Mapping (Minari >= 0.5, HDF5 storage):

* each trajectory is one Minari episode: ``observations [T+1, obs_dim]``, ``actions [T, act_dim]``,
  ``rewards``, ``terminations``, ``truncations`` as in safeil;
* costs go in ``infos["cost"]``, of length ``T + 1`` as Minari's ``DataCollector`` records infos (entry
  0 is the reset info, 0.0; entry ``t + 1`` is the cost of step ``t``); on import a length-``T``
  ``infos["cost"]`` is accepted as well;
* the episode seed is Minari's episode ``seed``; the expert and the episode return and cost are
  episode metadata (``expert``, ``episode_return``, ``episode_cost``);
* the dataset metadata holds ``safeil_env_id`` and ``safeil_metadata`` (the JSON of
  :attr:`ExpertDataset.metadata`); the environment spec is ``safeil/<env_id>`` when registered.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from safeil.data.dataset import ExpertDataset, Trajectory, box_space
from safeil.data.errors import DatasetError, LengthError, SchemaError

DEFAULT_IMPORTED_EXPERT = "minari"


def _minari() -> Any:
    try:
        import minari
    except ImportError as error:
        raise ImportError(
            f"Minari is not installed ({error}); install the optional extra with: pip install 'safeil[minari]'"
        ) from error
    return minari


@contextmanager
def _datasets_root(root: str | Path | None) -> Iterator[None]:
    """Point Minari's local dataset directory (``MINARI_DATASETS_PATH``) at ``root`` for the block."""
    if root is None:
        yield
        return
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())
    try:
        yield
    finally:
        if previous is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def _registered_spec(env_id: str) -> gym.envs.registration.EnvSpec | None:
    import safeil.envs  # noqa: F401  (registers the safeil/* ids)

    for candidate in (env_id, f"safeil/{env_id.removeprefix('safeil/')}"):
        if candidate in gym.registry:
            return gym.spec(candidate)
    return None


def export_minari(
    dataset: ExpertDataset,
    dataset_id: str,
    datasets_root: str | Path | None = None,
    author: str = "safeil",
    description: str | None = None,
) -> Path:
    """Write ``dataset`` as the local Minari dataset ``dataset_id``.

    Args:
        dataset: what to export.
        dataset_id: Minari id ``(namespace/)(env_name/)dataset_name-v(version)``, e.g.
            ``"safeil/PointGoal1/mixture-v0"``.
        datasets_root: Minari's datasets directory (default: ``MINARI_DATASETS_PATH`` or ``~/.minari/datasets``).
        author: recorded in the Minari metadata.
        description: recorded in the Minari metadata.

    Returns:
        The Minari dataset's directory.
    """
    minari = _minari()
    from minari.data_collector import EpisodeBuffer

    buffers = [
        EpisodeBuffer(
            id=index,
            seed=trajectory.seed,
            observations=trajectory.observations,
            actions=trajectory.actions,
            rewards=trajectory.rewards.tolist(),
            terminations=trajectory.terminations.tolist(),
            truncations=trajectory.truncations.tolist(),
            infos={"cost": np.concatenate([[0.0], trajectory.costs])},
        )
        for index, trajectory in enumerate(dataset.trajectories)
    ]
    spec = _registered_spec(dataset.env_id)
    with _datasets_root(datasets_root), warnings.catch_warnings():
        # Minari warns about unset author_email/code_permalink; they are optional.
        warnings.filterwarnings("ignore", category=UserWarning, module="minari")
        exported = minari.create_dataset_from_buffers(
            dataset_id=dataset_id,
            buffer=buffers,
            env=spec,
            observation_space=dataset.observation_space,
            action_space=dataset.action_space,
            algorithm_name="safeil expert collection",
            author=author,
            description=description or f"safeil expert trajectories on {dataset.env_id}; costs in infos['cost']",
            data_format="hdf5",
        )
        exported.storage.update_episode_metadata(
            [
                {
                    "expert": trajectory.expert,
                    "episode_return": trajectory.episode_return,
                    "episode_cost": trajectory.episode_cost,
                }
                for trajectory in dataset.trajectories
            ],
            episode_indices=range(dataset.num_trajectories),
        )
        exported.storage.update_metadata(
            {"safeil_env_id": dataset.env_id, "safeil_metadata": json.dumps(dict(dataset.metadata), sort_keys=True)}
        )
        return Path(exported.storage.data_path).parent


def import_minari(dataset_id: str, datasets_root: str | Path | None = None, env_id: str | None = None) -> ExpertDataset:
    """Read the local Minari dataset ``dataset_id`` as a validated :class:`ExpertDataset`.

    Args:
        dataset_id: a dataset in Minari's local directory.
        datasets_root: Minari's datasets directory (default: ``MINARI_DATASETS_PATH`` or ``~/.minari/datasets``).
        env_id: the environment id; default: the ``safeil_env_id`` metadata, else the dataset's env spec.

    Raises:
        SchemaError: for non-Box spaces or episodes without ``infos["cost"]``.
        DatasetError: any validation failure, naming the Minari dataset and the episode.
    """
    minari = _minari()
    where = f"minari:{dataset_id}"
    with _datasets_root(datasets_root):
        source = minari.load_dataset(dataset_id)
        metadata_raw = source.storage.metadata
        spec_id = source.env_spec.id if source.env_spec is not None else None
        resolved_env = env_id or metadata_raw.get("safeil_env_id") or spec_id
        if not resolved_env:
            raise SchemaError("the Minari dataset names no environment; pass env_id", path=where)
        spaces = []
        for name, space in (("observation", source.observation_space), ("action", source.action_space)):
            if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
                raise SchemaError(f"only one-dimensional Box {name} spaces can be imported, got {space}", path=where)
            spaces.append(box_space(space.low, space.high))
        episode_metadata = list(source.storage.get_episode_metadata(source.episode_indices))
        trajectories = []
        for index, (episode, info) in enumerate(zip(source.iterate_episodes(), episode_metadata, strict=True)):
            try:
                trajectories.append(_trajectory(episode, info, dataset_id))
            except DatasetError as error:
                raise error.located(path=where, trajectory=f"{index} (Minari episode {episode.id})") from None
    metadata: dict[str, Any] = {"kind": "imported", "minari_dataset_id": dataset_id}
    if "safeil_metadata" in metadata_raw:
        metadata["original_metadata"] = json.loads(metadata_raw["safeil_metadata"])
    try:
        return ExpertDataset(
            str(resolved_env).removeprefix("safeil/"), spaces[0], spaces[1], tuple(trajectories), metadata
        )
    except DatasetError as error:
        raise error.located(path=where) from None


def _trajectory(episode: Any, info: dict[str, Any], dataset_id: str) -> Trajectory:
    infos = episode.infos or {}
    if "cost" not in infos:
        raise SchemaError(f"the episode has no infos['cost'] (infos keys: {sorted(infos)}); safeil needs costs")
    length = len(episode.rewards)
    costs = np.asarray(infos["cost"], dtype=np.float64).reshape(-1)
    if costs.shape[0] == length + 1:
        costs = costs[1:]
    elif costs.shape[0] != length:
        raise LengthError(f"infos['cost'] has length {costs.shape[0]}, expected {length + 1} (or {length})")
    seed = info.get("seed")
    return Trajectory(
        observations=np.asarray(episode.observations, dtype=np.float64),
        actions=np.asarray(episode.actions, dtype=np.float64),
        rewards=np.asarray(episode.rewards, dtype=np.float64),
        costs=np.ascontiguousarray(costs),
        terminations=np.asarray(episode.terminations, dtype=bool),
        truncations=np.asarray(episode.truncations, dtype=bool),
        expert=str(info.get("expert", f"{DEFAULT_IMPORTED_EXPERT}:{dataset_id}")),
        seed=None if seed is None else int(seed),
    )
