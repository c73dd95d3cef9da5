# The README's CPU flag set for Discrete Policy, shared by the example jobs (source it; needs TEXT_ENCODER and
# IMAGE_SIZE). The paper defaults stay the defaults: these are plain --policy.* overrides.
CPU_POLICY_FLAGS=(
  --policy.type=discrete --policy.push_to_hub=false --policy.device=cpu
  --policy.text_encoder_name="$TEXT_ENCODER"
  --policy.vision_backbone=resnet18 --policy.pretrained_backbone_weights=null
  --policy.resize_images_to="[$IMAGE_SIZE,$IMAGE_SIZE]"
  --policy.hidden_dim=128 --policy.n_heads=4 --policy.dim_feedforward=512
  --policy.n_encoder_layers=2 --policy.n_decoder_layers=2
  --policy.codebook_size=256 --policy.latent_dim=32 --policy.n_latent=8
  --policy.chunk_size=16 --policy.n_action_steps=8 --policy.unet_down_dims="[64,128,256]"
  --policy.optimizer_lr=3e-4 --policy.optimizer_lr_diffusion=1e-3 --policy.scheduler_warmup_steps=50
)
