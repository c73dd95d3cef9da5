import pytest
import torch
from transformers import AutoTokenizer

from lerobot_discrete_policy.language_encoder import LanguageEncoder


def test_pooled_embeddings_are_cached_per_instruction_and_kept_out_of_state_dict(text_encoder_path):
    enc = LanguageEncoder(text_encoder_path)
    tok = AutoTokenizer.from_pretrained(text_encoder_path)
    t = tok(["push the puck", "open the drawer", "push the puck"], padding="max_length", max_length=12,
            return_tensors="pt")
    emb = enc(t["input_ids"], t["attention_mask"])
    assert emb.shape == (3, enc.embed_dim) and not emb.requires_grad
    assert torch.equal(emb[0], emb[2]) and not torch.allclose(emb[0], emb[1])
    assert len(enc._cache) == 2
    # The cache returns what the frozen model computes.
    direct = enc.text_model(input_ids=t["input_ids"][1:2], attention_mask=t["attention_mask"][1:2]).last_hidden_state
    m = t["attention_mask"][1:2, :, None].float()
    assert torch.allclose(emb[1], ((direct * m).sum(1) / m.sum(1))[0], atol=1e-5)
    assert enc.state_dict() == {} and not list(enc.parameters())


def test_missing_text_encoder_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="text_encoder_name"):
        LanguageEncoder(str(tmp_path / "no-such-model"))


def test_an_instruction_embeds_the_same_whatever_batch_it_first_came_in(text_encoder_path):
    # A resumed run rebuilds the cache from other batches than the uninterrupted run; the bits must not change.
    tok = AutoTokenizer.from_pretrained(text_encoder_path)
    texts = ["push the puck", "open the drawer", "press the button from the top", "reach the goal"]
    alone = LanguageEncoder(text_encoder_path)
    t = tok(texts[:1], padding="max_length", max_length=12, return_tensors="pt")
    first_alone = alone(t["input_ids"], t["attention_mask"])[0]
    mixed = LanguageEncoder(text_encoder_path)
    t = tok(texts[::-1] * 3, padding="max_length", max_length=12, return_tensors="pt")
    first_mixed = mixed(t["input_ids"], t["attention_mask"])[3]
    assert torch.equal(first_alone, first_mixed)
