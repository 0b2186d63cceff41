import socket

import torch
import torch.multiprocessing as mp
from safetensors.torch import load_file
from synthetic_training import ddp_gradient_worker, ddp_worker, first_step_gradients

from mtgnav.training.checkpoint import load_state_tensors, read_meta


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_cpu_ranks_train_in_lock_step(tmp_path):
    mp.spawn(ddp_worker, args=(2, free_port(), str(tmp_path)), nprocs=2, join=True)
    a = load_file(tmp_path / "rank0.safetensors")
    b = load_file(tmp_path / "rank1.safetensors")
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    last = tmp_path / "run" / "checkpoints" / "last"
    meta = read_meta(last)
    # 16 samples over 2 ranks at batch 4: 2 steps per epoch, 2 epochs.
    assert (meta.step, meta.epoch, meta.state["world_size"]) == (4, 2, 2)
    saved = load_file(last / "model.safetensors")
    assert all(torch.equal(saved[k], a[k]) for k in a)
    rng = load_state_tensors(last)
    assert not torch.equal(rng["rank0.torch"], rng["rank1.torch"])


def test_ddp_gradients_after_one_step_equal_one_process_on_the_same_global_batch(tmp_path):
    per_rank = 4
    mp.spawn(
        ddp_gradient_worker, args=(2, free_port(), str(tmp_path), per_rank), nprocs=2, join=True
    )
    ranks = [load_file(tmp_path / f"grad-rank{r}.safetensors") for r in range(2)]
    torch.set_num_threads(1)
    single = first_step_gradients(rank=0, world=1, per_rank=2 * per_rank)
    half = first_step_gradients(rank=0, world=1, per_rank=per_rank)  # rank 0's batch alone
    assert ranks[0].keys() == ranks[1].keys() == single.keys()
    assert any(g.abs().max() > 1e-3 for g in single.values())
    for name, g in single.items():
        for r in ranks:
            assert (r[name] - g).abs().max() <= 1e-6, name
    # The all-reduce is what makes them equal: rank 0's half alone gives other gradients.
    assert max(float((half[n] - g).abs().max()) for n, g in single.items()) > 1e-3
