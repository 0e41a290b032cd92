"""Saving and loading a model without running code from the file (docs/guide/security.md).

:class:`SafeLoadingMixin` overrides SB3's ``load``, ``set_parameters`` and ``load_replay_buffer``: every file goes
through :class:`~sb3_maxent.common.serialization.ModelArchive` (or the allow-list unpickler), and is checked before
it replaces anything the model has. SB3 keeps this apart from the training loop in ``save_util.py``; so does the
package.
"""

from __future__ import annotations

import copy
import io
import math
import os
import pathlib
from collections.abc import Iterable
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.preprocessing import get_action_dim, get_obs_shape
from stable_baselines3.common.save_util import recursive_getattr, save_to_zip_file
from stable_baselines3.common.type_aliases import GymEnv
from stable_baselines3.common.utils import get_device
from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

from sb3_maxent.common.serialization import (
    ModelArchive,
    ModelLoadError,
    check_finite_tensors,
    check_network_fits,
    load_pickle,
)

SelfSafeLoading = TypeVar("SelfSafeLoading", bound="SafeLoadingMixin")


def machine_memory() -> int:
    """The machine's physical memory in bytes (0 where unknown)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 0


def _check_buffer_memory(data: dict[str, Any], path: Any) -> None:
    """A saved ``buffer_size`` whose replay buffer could not fit in this machine's memory is refused before the
    model allocates it (the observation and action spaces give a transition's bytes)."""
    size, n_envs = data.get("buffer_size"), data.get("n_envs", 1)
    if not isinstance(size, int) or not isinstance(n_envs, int) or size <= 0:
        return
    per_transition = 16  # reward, done, timeout
    obs_shape = get_obs_shape(data["observation_space"])
    shapes = obs_shape.values() if isinstance(obs_shape, dict) else [obs_shape]
    for shape, space in zip(shapes, _leaf_spaces(data["observation_space"]), strict=False):
        per_transition += 2 * int(np.prod(shape)) * np.dtype(getattr(space, "dtype", None) or np.float32).itemsize
    per_transition += 8 * get_action_dim(data["action_space"])
    need, have = size * max(n_envs, 1) * per_transition, machine_memory()
    if have and need > have:
        raise ModelLoadError(
            path,
            "data/buffer_size",
            f"buffer_size={size:,} needs about {need / 2**30:,.1f} GiB for its replay buffer; this machine has "
            f"{have / 2**30:,.1f} GiB.",
        )


def _check_network_sizes(data: dict[str, Any], params: dict[str, Any], path: Any) -> None:
    """The networks the saved ``policy_kwargs`` and spaces ask for fit the tensors the file holds
    (:func:`~sb3_maxent.common.serialization.check_network_fits`), before ``_setup_model`` allocates them."""
    kwargs = data.get("policy_kwargs") if isinstance(data.get("policy_kwargs"), dict) else {}
    check_network_fits(
        kwargs, data["observation_space"], data["action_space"], params.get("policy"), path, "data/policy_kwargs"
    )


def _leaf_spaces(space: Any) -> list[Any]:
    from gymnasium import spaces

    return list(space.spaces.values()) if isinstance(space, spaces.Dict) else [space]


class SafeLoadingMixin:
    """SB3's loading methods, checked and all or nothing, and SB3's ``save``; put it before SB3's ``BaseAlgorithm``
    in the bases."""

    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """SB3's ``save`` (stable_baselines3/common/base_class.py), step for step, with :meth:`_saved_values` added to
        the attributes it saves. The parameters are SB3's."""
        data = {**self.__dict__, **self._saved_values()}
        excluded = set(exclude or []).union(self._excluded_save_params())  # type: ignore[attr-defined]
        if include is not None:
            excluded = excluded.difference(include)
        state_dicts_names, torch_variable_names = self._get_torch_save_params()  # type: ignore[attr-defined]
        # the objects saved as state dicts and tensors are not saved as data
        excluded.update(name.split(".")[0] for name in state_dicts_names + torch_variable_names)
        for name in excluded:
            data.pop(name, None)
        pytorch_variables = {name: recursive_getattr(self, name) for name in torch_variable_names}
        params = self.get_parameters()  # type: ignore[attr-defined]
        save_to_zip_file(path, data=data, params=params, pytorch_variables=pytorch_variables)

    def _saved_values(self) -> dict[str, Any]:
        """Values that :meth:`save` writes beside the instance's attributes, under their names (none by default): a
        property that another class's ``load`` reads as an attribute."""
        return {}

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfSafeLoading],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        trusted: bool = False,
        **kwargs: Any,
    ) -> SelfSafeLoading:
        """SB3's ``load``, without running code from the file: pickled parts go through an allow-list.

        The zip is read once and checked before the model is built: members present, CRCs right, tensors
        readable and finite, every pickled entry of ``data`` a known data type. Any failure raises
        :class:`~sb3_maxent.common.serialization.ModelLoadError` naming the file and the part.

        The other parameters are SB3's.

        :param trusted: unpickle with cloudpickle as SB3 does (only for files you made yourself: it can
            run code from the file)
        :param custom_objects: as in SB3: entries of ``data`` to replace instead of decoding them
        """
        archive = ModelArchive(path, device=get_device(device), trusted=trusted, custom_objects=custom_objects)
        if isinstance(kwargs.get("policy_kwargs"), dict):
            kwargs["policy_kwargs"] = cls._with_added_policy_kwargs(kwargs["policy_kwargs"], archive)
        if print_system_info:
            from stable_baselines3.common.utils import get_system_info

            print("== CURRENT SYSTEM INFO ==")
            get_system_info()
        try:
            model = cls._model_from_archive(archive, env, device, force_reset, kwargs)
        except ModelLoadError as error:
            raise ModelLoadError(path, error.part, error.reason) from error
        except (KeyError, ValueError, RuntimeError, TypeError, AttributeError, AssertionError, IndexError) as error:
            raise ModelLoadError(path, "model", f"{type(error).__name__}: {error}") from error
        model._check_variables(path)
        return model

    @classmethod
    def _model_from_archive(
        cls: type[SelfSafeLoading],
        archive: ModelArchive,
        env: GymEnv | None,
        device: th.device | str,
        force_reset: bool,
        kwargs: dict[str, Any],
    ) -> SelfSafeLoading:
        """SB3's ``BaseAlgorithm.load`` (stable_baselines3/common/base_class.py) on what :class:`ModelArchive` read
        and checked, so that nothing reads the file a second time (SB3's ``load_from_zip_file`` would read the
        tensors again with ``torch.load``). Each step is SB3's, in SB3's order; the entries of ``data`` set on the
        model are checked to be attributes, never methods or properties of the class."""
        from stable_baselines3.common.save_util import recursive_setattr
        from stable_baselines3.common.utils import check_for_correct_spaces
        from stable_baselines3.common.vec_env.patch_gym import _convert_space

        data = archive.model_data()
        path = archive.path
        for key in data:
            cls._check_data_key(key, path)
        policy_kwargs = data.get("policy_kwargs")
        if isinstance(policy_kwargs, dict):
            policy_kwargs = data["policy_kwargs"] = dict(policy_kwargs)
            policy_kwargs.pop("device", None)  # the stored device is replaced with ours
            saved_net_arch = policy_kwargs.get("net_arch")
            if saved_net_arch and isinstance(saved_net_arch, list) and isinstance(saved_net_arch[0], dict):
                policy_kwargs["net_arch"] = saved_net_arch[0]  # SB3 < 1.8's format
        if "policy_kwargs" in kwargs and kwargs["policy_kwargs"] != data.get("policy_kwargs"):
            raise ValueError(
                f"The specified policy kwargs do not equal the stored policy kwargs."
                f"Stored kwargs: {data.get('policy_kwargs')}, specified kwargs: {kwargs['policy_kwargs']}"
            )
        for key in ("observation_space", "action_space"):
            if key not in data:
                raise ModelLoadError(path, f"data/{key}", "it is missing: the spaces are needed to check an env.")
            data[key] = _convert_space(data[key])
        from stable_baselines3.common.policies import BasePolicy

        policy_class = data.get("policy_class")
        if not (isinstance(policy_class, type) and issubclass(policy_class, BasePolicy)):
            raise ModelLoadError(path, "data/policy_class", f"it is {policy_class!r}, not a policy class.")
        buffer_class = data.get("replay_buffer_class")
        if buffer_class is not None and not (isinstance(buffer_class, type) and issubclass(buffer_class, ReplayBuffer)):
            raise ModelLoadError(
                path, "data/replay_buffer_class", f"it is {buffer_class!r}, not a replay buffer class."
            )
        _check_network_sizes(data, archive.params, path)
        if env is not None:
            env = cls._wrap_env(env, data.get("verbose", 0))
            check_for_correct_spaces(env, data["observation_space"], data["action_space"])
            if force_reset:
                data["_last_obs"] = None  # SB3 GH#597: the env is reset before training
            data["n_envs"] = env.num_envs  # SB3 GH#1018
        _check_buffer_memory(data, path)
        model = cls(policy=data["policy_class"], env=env, device=device, _init_setup_model=False)
        model.__dict__.update(data)
        model.__dict__.update(kwargs)
        model._setup_model()
        model._check_parameter_names(model._renamed_parameters(archive.params), path)
        model.set_parameters(archive.params, exact_match=True, device=device)
        if archive.pytorch_variables is not None:
            # each name is an attribute path that SB3 would follow wherever it leads: only the variables this model
            # saves are set
            expected = set(model._get_torch_save_params()[1])
            for name, value in archive.pytorch_variables.items():
                if value is None:  # SAC/TQC with a constant temperature save None
                    continue
                if name not in expected:  # SB3's SAC saves ent_coef_tensor, which MaxEntSAC rebuilds: never set
                    continue
                if not isinstance(value, th.Tensor):
                    raise ModelLoadError(path, "pytorch_variables.pth", f"{name} is not a tensor.")
                recursive_setattr(model, f"{name}.data", value.data)
        if model.use_sde:
            model.policy.reset_noise()  # SB3 GH#44: sample gSDE's exploration matrix on the right device
        return model

    @classmethod
    def _check_data_key(cls, key: Any, path: Any) -> None:
        """An entry of ``data`` becomes an attribute of the model: it must not shadow a method or a class constant
        (an upper-case class attribute such as ``TARGET_UPDATE_UNIT``: what the class is, never the file's to set)."""
        if not isinstance(key, str) or not key.isidentifier() or key.startswith("__"):
            raise ModelLoadError(path, "data", f"it has an entry named {key!r}, which is not an attribute name.")
        import inspect

        try:
            attribute = inspect.getattr_static(cls, key)
        except AttributeError:
            return
        if inspect.isfunction(attribute) or isinstance(attribute, (classmethod, staticmethod)):
            raise ModelLoadError(path, f"data/{key}", f"{key} is a method of {cls.__name__}; a file cannot replace it.")
        if key.isupper():
            raise ModelLoadError(path, f"data/{key}", f"{key} is a constant of {cls.__name__}; a file cannot set it.")

    #: keys the algorithm writes into its own copy of ``policy_kwargs`` (SB3's OffPolicyAlgorithm adds ``use_sde``)
    ADDED_POLICY_KWARGS: ClassVar[tuple[str, ...]] = ("use_sde",)

    @classmethod
    def _with_added_policy_kwargs(cls, given: dict[str, Any], archive: ModelArchive) -> dict[str, Any]:
        """The caller's ``policy_kwargs`` plus the keys the algorithm added itself when it was saved, so that SB3's
        ``load`` does not report them as a difference (SB3 writes them into the caller's own dict; the package
        copies it first, so the caller's dict never has them)."""
        stored = archive.entries.get("policy_kwargs", archive.data.get("policy_kwargs"))
        if not isinstance(stored, dict):
            return given
        merged = dict(given)
        for key in cls.ADDED_POLICY_KWARGS:
            if key in stored and key not in merged:
                merged[key] = stored[key]
        return merged

    def _expected_variable_shapes(self) -> dict[str, tuple[int, ...]]:
        """Shapes of the plain tensors saved beside the state dicts (SB3 assigns them without a check); the algorithm
        names its own (none by default)."""
        return {}

    def _check_variables(self, path: Any) -> None:
        for name, shape in self._expected_variable_shapes().items():
            value = recursive_getattr(self, name)
            if tuple(value.shape) != shape:
                raise ModelLoadError(
                    path, "pytorch_variables.pth", f"{name} has shape {tuple(value.shape)}, not {shape}."
                )

    def set_parameters(
        self,
        load_path_or_dict: str | pathlib.Path | io.BufferedIOBase | dict[str, Any],
        exact_match: bool = True,
        device: th.device | str = "auto",
    ) -> None:
        """SB3's ``set_parameters``, all or nothing: on any failure the model keeps its previous parameters.

        Raises :class:`~sb3_maxent.common.serialization.ModelLoadError` for damaged files, missing
        objects, tensors of the wrong shape and NaN or inf values.
        """
        if isinstance(load_path_or_dict, dict):
            where: Any = "<parameters dict>"
            params = load_path_or_dict
            check_finite_tensors(params, where, "parameters")
        else:
            where = load_path_or_dict
            params = ModelArchive(load_path_or_dict, device=get_device(device), decode_data=False).params
        params = self._renamed_parameters(params)
        if not isinstance(load_path_or_dict, dict):
            self._check_parameter_names(params, where)
        self._check_saved_optimizers(params, where)
        backup = copy.deepcopy(self.get_parameters())
        try:
            super().set_parameters(params, exact_match=exact_match, device=device)
            self._check_optimizer_states(where)
        except Exception as error:
            for name, state in backup.items():
                recursive_getattr(self, name).load_state_dict(state)
            if isinstance(error, ModelLoadError):
                raise
            if isinstance(error, (KeyError, ValueError, RuntimeError, TypeError, IndexError)):
                raise ModelLoadError(where, "parameters", f"{type(error).__name__}: {error}") from error
            raise

    def _check_parameter_names(self, params: dict[str, Any], where: Any) -> None:
        """A file's member names are attribute paths that SB3's ``set_parameters`` follows with
        ``recursive_getattr`` (``policy.__class__`` would reach a class): only the objects this model saves. A dict
        the caller builds in code is the caller's, and keeps SB3's rules."""
        expected = set(self._get_torch_save_params()[0])
        unknown = sorted(str(name) for name in params if name not in expected)
        if unknown:
            raise ModelLoadError(
                where, "parameters", f"{unknown} are not objects this model saves (it saves {sorted(expected)})."
            )

    #: names an earlier file may use for a part this class saves under another name (new name -> old name)
    LEGACY_PARAMETER_NAMES: ClassVar[dict[str, str]] = {}

    def _renamed_parameters(self, params: dict[str, Any]) -> dict[str, Any]:
        """``params`` with parts saved under an old name (:attr:`LEGACY_PARAMETER_NAMES`) under the current one."""
        expected = set(self._get_torch_save_params()[0])
        renamed = dict(params)
        for new, old in self.LEGACY_PARAMETER_NAMES.items():
            if new in expected and new not in renamed and old in renamed:
                renamed[new] = renamed.pop(old)
        return renamed

    def _check_saved_optimizers(self, params: dict[str, Any], where: Any) -> None:
        """Before any optimizer loads a saved state: its hyperparameters in range (torch's constructors check them,
        ``load_state_dict`` does not: betas in [0, 1), eps, weight decay and the learning rate finite and >= 0) and
        each moment of the shape of its parameter (``load_state_dict`` would cast a mis-shaped one first)."""
        for name in self._get_torch_save_params()[0]:
            saved, optimizer = params.get(name), recursive_getattr(self, name)
            if saved is None or not isinstance(optimizer, th.optim.Optimizer):
                continue
            part = f"{name}.pth"
            if not (isinstance(saved, dict) and isinstance(saved.get("param_groups"), list)):
                raise ModelLoadError(where, part, "it is not an optimizer's state (no param_groups).")
            for group in saved["param_groups"]:
                if not isinstance(group, dict):
                    raise ModelLoadError(where, part, "a param group is not a dict.")
                for key in ("lr", "eps", "weight_decay"):
                    value = group.get(key, 0.0)
                    value = float(value) if isinstance(value, th.Tensor) and value.numel() == 1 else value
                    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < math.inf:
                        raise ModelLoadError(where, part, f"its {key} = {value!r}; it must be finite and >= 0.")
                betas = group.get("betas", (0.0, 0.0))
                if not (
                    isinstance(betas, (tuple, list))
                    and all(isinstance(b, (int, float)) and not isinstance(b, bool) and 0 <= b < 1 for b in betas)
                ):
                    raise ModelLoadError(where, part, f"its betas = {betas!r}; each must lie in [0, 1).")
            model_params = [param for group in optimizer.param_groups for param in group["params"]]
            state = saved.get("state", {})
            if not isinstance(state, dict):
                raise ModelLoadError(where, part, "its state is not a dict.")
            for index, moments in state.items():
                if not (isinstance(index, int) and 0 <= index < len(model_params) and isinstance(moments, dict)):
                    raise ModelLoadError(where, part, f"its state names parameter {index!r}, which it does not have.")
                for key, value in moments.items():
                    if isinstance(value, th.Tensor) and value.dim() > 0 and value.shape != model_params[index].shape:
                        raise ModelLoadError(
                            where,
                            part,
                            f"optimizer state {key!r} has shape {tuple(value.shape)} for a parameter of "
                            f"shape {tuple(model_params[index].shape)}.",
                        )

    def _check_optimizer_states(self, where: Any) -> None:
        """Adam's moments must match their parameters (``load_state_dict`` of an optimizer does not check)."""
        for name in self._get_torch_save_params()[0]:
            optimizer = recursive_getattr(self, name)
            if not isinstance(optimizer, th.optim.Optimizer):
                continue
            for group in optimizer.param_groups:
                for param in group["params"]:
                    for key, value in optimizer.state.get(param, {}).items():
                        if isinstance(value, th.Tensor) and value.dim() > 0 and value.shape != param.shape:
                            raise ModelLoadError(
                                where,
                                f"{name}.pth",
                                f"optimizer state {key!r} has shape {tuple(value.shape)} for a parameter of "
                                f"shape {tuple(param.shape)}.",
                            )

    def load_replay_buffer(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        truncate_last_traj: bool = True,
        trusted: bool = False,
    ) -> None:
        """SB3's ``load_replay_buffer`` through the allow-list unpickler, checked before it replaces anything.

        The buffer must be a ``ReplayBuffer`` whose observation and action shapes and number of envs
        match this model, with finite contents; otherwise
        :class:`~sb3_maxent.common.serialization.ModelLoadError` is raised and the current buffer stays.

        The other parameters are SB3's.

        :param trusted: unpickle with cloudpickle as SB3 does (only for files you made yourself)
        """
        buffer = load_pickle(path, "replay buffer", trusted)
        self._check_replay_buffer(buffer, path)
        missing = object()
        previous = self.__dict__.get("replay_buffer", missing)  # SB3's test_her deletes it before loading
        self.replay_buffer = buffer
        try:
            if isinstance(buffer, HerReplayBuffer):
                if self.env is None:
                    raise ModelLoadError(path, "replay buffer", "a HerReplayBuffer needs the model to have an env.")
                buffer.set_env(self.env)
                if truncate_last_traj:
                    buffer.truncate_last_trajectory()
            # the saved device may not exist here (SB3 GH#1561)
            buffer.device = self.device
        except Exception:
            if previous is missing:
                del self.replay_buffer
            else:
                self.replay_buffer = previous
            raise

    def _check_replay_buffer(self, buffer: Any, path: Any) -> None:
        part = "replay buffer"
        if not isinstance(buffer, ReplayBuffer):
            raise ModelLoadError(path, part, f"the file holds a {type(buffer).__name__}, not a ReplayBuffer.")
        current = self.__dict__.get("replay_buffer")
        expected = type(current) if current is not None else getattr(self, "replay_buffer_class", None)
        if isinstance(expected, type) and type(buffer) is not expected:
            raise ModelLoadError(
                path, part, f"the file holds a {type(buffer).__name__}; this model samples a {expected.__name__}."
            )
        expected_obs = get_obs_shape(self.observation_space)
        if isinstance(buffer, DictReplayBuffer) != isinstance(expected_obs, dict) or (buffer.obs_shape != expected_obs):
            raise ModelLoadError(
                path, part, f"its observations have shape {buffer.obs_shape}, the model's have {expected_obs}."
            )
        if buffer.action_dim != get_action_dim(self.action_space) or buffer.n_envs != self.n_envs:
            raise ModelLoadError(
                path,
                part,
                f"it was filled with action_dim={buffer.action_dim}, n_envs={buffer.n_envs}; the model has "
                f"action_dim={get_action_dim(self.action_space)}, n_envs={self.n_envs}.",
            )
        for name in ("observations", "next_observations"):
            value = getattr(buffer, name, None)
            if value is not None and isinstance(value, dict) != isinstance(expected_obs, dict):
                kind = "a dict of arrays" if isinstance(expected_obs, dict) else "an array"
                raise ModelLoadError(path, f"{part}/{name}", f"it is a {type(value).__name__}, not {kind}.")
        self._check_replay_buffer_layout(buffer, path)
        arrays = {}
        for name in ("observations", "next_observations"):
            value = getattr(buffer, name, None)
            if name == "next_observations" and buffer.optimize_memory_usage:
                continue
            arrays.update({f"{name}/{k}": v for k, v in value.items()} if isinstance(value, dict) else {name: value})
        arrays.update(actions=buffer.actions, rewards=buffer.rewards)
        filled = buffer.buffer_size if buffer.full else buffer.pos
        for name, array in arrays.items():
            if np.issubdtype(array.dtype, np.floating) and not np.isfinite(array[:filled]).all():
                raise ModelLoadError(path, f"{part}/{name}", "it contains NaN or inf values.")
        self._check_replay_buffer_values(buffer, filled, path)
        if isinstance(buffer, HerReplayBuffer):
            self._check_her_episodes(buffer, path)

    def _check_her_episodes(self, buffer: HerReplayBuffer, path: Any) -> None:
        """A HER buffer's episode bookkeeping: ``ep_start`` and ``ep_length`` integers of shape
        ``(buffer_size, n_envs)`` inside the buffer, ``_current_ep_start`` one integer per env inside it."""
        part = "replay buffer"
        size, lead = buffer.buffer_size, (buffer.buffer_size, buffer.n_envs)
        for name, shape in (("ep_start", lead), ("ep_length", lead), ("_current_ep_start", (buffer.n_envs,))):
            array = getattr(buffer, name, None)
            if not isinstance(array, np.ndarray) or array.shape != shape or array.dtype.kind not in "iu":
                found = f"{array.dtype} {array.shape}" if isinstance(array, np.ndarray) else type(array).__name__
                raise ModelLoadError(path, f"{part}/{name}", f"it is {found}, not integers of shape {shape}.")
            if (array < 0).any() or (array > size).any():
                raise ModelLoadError(path, f"{part}/{name}", f"it holds values outside [0, buffer_size={size}].")

    def _check_replay_buffer_values(self, buffer: ReplayBuffer, filled: int, path: Any) -> None:
        """Values, not only types: ``dones`` and ``timeouts`` in {0, 1}, actions inside the action space (as the
        buffer stores them: indices for ``Discrete``, bounds for ``Box``), for the transitions it holds."""
        from gymnasium import spaces

        part = "replay buffer"
        for name in ("dones", "timeouts"):
            values = getattr(buffer, name)[:filled]
            if not np.isin(values, (0.0, 1.0)).all():
                raise ModelLoadError(path, f"{part}/{name}", "it holds values other than 0 and 1.")
        actions = buffer.actions[:filled].reshape(-1, get_action_dim(self.action_space))
        space = self.action_space
        if isinstance(space, spaces.Box):
            low, high = (np.broadcast_to(bound.reshape(-1), actions.shape[1:]) for bound in (space.low, space.high))
            inside = (actions >= low) & (actions <= high)
            # SB3 stores actions scaled to [-1, 1] for squashed policies (SAC's family): those bounds count too
            inside |= (actions >= -1.0) & (actions <= 1.0)
        elif isinstance(space, spaces.Discrete):
            inside = (actions >= space.start) & (actions < space.start + space.n) & (actions == np.round(actions))
        elif isinstance(space, spaces.MultiDiscrete):
            nvec = space.nvec.reshape(-1)
            inside = (actions >= 0) & (actions < nvec) & (actions == np.round(actions))
        elif isinstance(space, spaces.MultiBinary):
            inside = np.isin(actions, (0, 1))
        else:
            return
        if not inside.all():
            raise ModelLoadError(path, f"{part}/actions", f"it holds actions outside the action space {space}.")

    def _check_replay_buffer_layout(self, buffer: ReplayBuffer, path: Any) -> None:
        """Every array of the buffer has the shape ``(buffer_size, n_envs, ...)`` and a numeric dtype that its
        space implies, and ``pos``/``full`` fit ``buffer_size``: a buffer that looks right outside but not inside
        would fail later in ``learn`` with a bare ``IndexError`` or ``ValueError``."""
        part = "replay buffer"
        size = buffer.buffer_size
        if not (isinstance(size, int) and size >= 1 and isinstance(buffer.full, (bool, np.bool_))):
            raise ModelLoadError(path, part, f"buffer_size={size!r} and full={buffer.full!r} are not valid.")
        if not (isinstance(buffer.pos, (int, np.integer)) and 0 <= buffer.pos < size):
            raise ModelLoadError(path, part, f"its position pos={buffer.pos!r} is outside [0, buffer_size={size}).")
        lead = (size, buffer.n_envs)
        expected: dict[str, tuple[Any, tuple[int, ...]]] = {}
        obs_shape = get_obs_shape(self.observation_space)
        names = ["observations"] + ([] if buffer.optimize_memory_usage else ["next_observations"])
        for name in names:
            if isinstance(obs_shape, dict):
                for key, shape in obs_shape.items():
                    space = self.observation_space[key]  # type: ignore[index]
                    expected[f"{name}/{key}"] = (getattr(buffer, name, {}).get(key), (*lead, *shape), space.dtype)
            else:
                expected[name] = (getattr(buffer, name, None), (*lead, *obs_shape), self.observation_space.dtype)
        expected["actions"] = (buffer.actions, (*lead, get_action_dim(self.action_space)), None)
        for name in ("rewards", "dones", "timeouts"):
            expected[name] = (getattr(buffer, name, None), lead, np.float32)
        for name, (array, shape, dtype) in expected.items():
            if not isinstance(array, np.ndarray) or array.shape != shape:
                found = array.shape if isinstance(array, np.ndarray) else type(array).__name__
                raise ModelLoadError(path, f"{part}/{name}", f"it has shape {found}, expected {shape}.")
            if array.dtype.kind not in "biuf" or (dtype is not None and array.dtype != np.dtype(dtype)):
                want = np.dtype(dtype) if dtype is not None else "a numeric dtype"
                raise ModelLoadError(path, f"{part}/{name}", f"it has dtype {array.dtype}, expected {want}.")
