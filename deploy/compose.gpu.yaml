# Override for hosts with NVIDIA GPUs and the NVIDIA Container Toolkit: the sim workers get
# the GPU (Vulkan through the driver's ICD). docker compose -f compose.yaml -f compose.gpu.yaml up
services:
  sim-worker:
    environment:
      NVIDIA_DRIVER_CAPABILITIES: compute,utility,graphics
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: 1
              capabilities: [gpu, compute, utility, graphics]
