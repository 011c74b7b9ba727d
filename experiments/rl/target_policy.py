"""Writes the target network of a run's `train-state.bin` (its soft-updated copy, θ⁻) as a
policy file `rearrange eval` reads: the header of a policy file of the same moment (the
primary network, e.g. the last `policy-epNNNNNN.safetensors`) with each tensor's bytes taken
from the state's target network instead. Each tensor is located in the state's flat primary
vector by its bytes (checked: found exactly once, and the tensors cover the file), so the
state's parameter order need not be known, and a policy file of another moment is refused.
Usage: python3 experiments/rl/target_policy.py DIR/train-state.bin DIR/policy-ep004000.safetensors OUT.safetensors
"""
import json, struct, sys
state, policy, out = sys.argv[1:4]
pol = open(policy, 'rb').read()
hlen = struct.unpack('<Q', pol[:8])[0]
header = json.loads(pol[8:8 + hlen])
data = pol[8 + hlen:]
n = len(data) // 4
with open(state, 'rb') as f:
    f.read(8)
    slen = struct.unpack('<Q', f.read(8))[0]
    f.read(slen)
    primary = f.read(4 * n)
    target = f.read(4 * n)
new = bytearray(data)
covered = 0
for name, t in header.items():
    if name == '__metadata__':
        continue
    a, b = t['data_offsets']
    chunk = data[a:b]
    at = primary.find(chunk)
    assert at >= 0 and at % 4 == 0 and primary.find(chunk, at + 1) < 0, name
    new[a:b] = target[at:at + (b - a)]
    covered += b - a
assert covered == len(data)
open(out, 'wb').write(pol[:8 + hlen] + bytes(new))
print(out, n, 'parameters; every tensor found once in the primary network')
