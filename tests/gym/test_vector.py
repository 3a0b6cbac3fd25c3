"""NavigateVectorEnv: world i is NavigateEnv seeded s + i, step for step, in both
autoreset modes and on several threads; Gymnasium's make_vec finds it; bad input is
named."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pernav_gym  # noqa: F401
from pernav_gym import NavigateEnv, NavigateVectorEnv


@pytest.mark.parametrize("mode,threads", [(AutoresetMode.NEXT_STEP, 1), (AutoresetMode.NEXT_STEP, 2),
                                          (AutoresetMode.SAME_STEP, 2)])
def test_each_world_is_the_single_environment_of_its_seed(mode, threads):
    n, seed = 17, 40
    vec = NavigateVectorEnv(n, world="corridor", autoreset_mode=mode, threads=threads, reward__max_steps=25)
    singles = [NavigateEnv(world="corridor", reward__max_steps=25) for _ in range(n)]
    obs, infos = vec.reset(seed=seed)
    assert obs.shape == (n, 21) and obs.dtype == np.float32 and infos["action_mask"].shape == (n, 20)
    expected = [env.reset(seed=seed + i) for i, env in enumerate(singles)]
    assert np.array_equal(obs, np.stack([o for o, _ in expected]))
    assert [int(s) for s in infos["episode_seed"]] == [i["episode_seed"] for _, i in expected]
    ended = [False] * n
    rng = np.random.default_rng(1)
    restarts = 0
    for t in range(120):
        actions = rng.integers(20, size=n)
        obs, rewards, terminated, truncated, infos = vec.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:  # next-step autoreset: this step started world i's next episode
                o, info = env.reset()
                assert infos["_episode_seed"][i] and int(infos["episode_seed"][i]) == info["episode_seed"]
                assert rewards[i] == 0.0 and not terminated[i] and not truncated[i]
                ended[i] = False
                restarts += 1
            else:
                o, r, term, trunc, info = env.step(int(actions[i]))
                assert (rewards[i], terminated[i], truncated[i]) == (r, term, trunc), f"world {i} step {t}"
                assert infos["outcome"][i] == info["outcome"]
                if term or trunc:
                    if mode == AutoresetMode.SAME_STEP:
                        assert infos["_final_obs"][i] and np.array_equal(infos["final_obs"][i], o)
                        o, info = env.reset()
                        assert int(infos["episode_seed"][i]) == info["episode_seed"]
                        restarts += 1
                    else:
                        ended[i] = True
            assert np.array_equal(obs[i], o), f"world {i} step {t}"
            assert np.array_equal(infos["action_mask"][i], info["action_mask"])
    assert restarts >= n, f"episodes ended and started again: {restarts}"


def test_make_vec_finds_the_vector_environment_and_it_renders():
    envs = gym.make_vec("pernav/Navigate-v0", num_envs=3, vectorization_mode="vector_entry_point", world="corridor")
    assert isinstance(envs, NavigateVectorEnv)
    assert envs.action_space.shape == (3,) and envs.single_action_space.n == 20
    obs, _ = envs.reset(seed=0)
    assert envs.observation_space.contains(obs)
    frames = envs.render()
    assert len(frames) == 3 and all(f.ndim == 3 for f in frames)
    a, _ = NavigateVectorEnv(3, world="corridor").reset(seed=5)
    b, _ = NavigateVectorEnv(3, world="corridor").reset(seed=5)
    assert np.array_equal(a, b)


def test_bad_input_is_refused_by_name():
    with pytest.raises(ValueError, match="num_envs"):
        NavigateVectorEnv(0, world="corridor")
    with pytest.raises(ValueError, match="reward.goal_distanse"):
        NavigateVectorEnv(2, world="corridor", reward__goal_distanse=1.0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        NavigateVectorEnv(2, world="corridor", autoreset_mode=AutoresetMode.DISABLED)
    envs = NavigateVectorEnv(2, world="corridor")
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="actions: 3 given for 2 worlds"):
        envs.step(np.array([0, 1, 2]))
    with pytest.raises(ValueError, match="world 1: action 20 is not in 0..20"):
        envs.step(np.array([0, 20]))
