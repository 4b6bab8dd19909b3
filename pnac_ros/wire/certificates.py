"""
The deployment messages of the learner: /pnac/deployment and /pnac/deployment_certificate.

A deployment test (pnac_ros.core.deployment, High Confidence Policy Improvement: Thomas,
Theocharous & Ghavamzadeh, ICML 2015) ends with two messages, both reliable and transient
local (the last 100 kept), both recorded:

- /pnac/deployment (std_msgs/Float64MultiArray, the layout and tag convention of
  /pnac/gains): the deployed gains theta_D after the test, tagged ``deployment tests=T
  test=j deployed=0|1 episode=e seq=S mac=HEX`` (T tests decided so far, test j decided
  after plant episode e - 1; ``deployed=1``: the candidate became theta_D). At start the
  learner publishes theta_D once with ``deployment tests=T seq=S`` only. Signed with the
  gains key exactly like gains (pnac_ros.wire.gains_auth: the code covers the tag before
  `` mac=`` and the values); the kind ``deployment`` is in the signed tag, so a
  deployment replayed on /pnac/gains is not gains (the controller's gate refuses a signed
  message of another kind).
- /pnac/deployment_certificate (std_msgs/String): the certificate of test j as one JSON
  object (keys sorted): ``seq`` (of its /pnac/deployment message), test, episodes (pairs),
  mean_difference, std, lower_bound, upper_bound, delta, margin, deployed, worse,
  candidate, incumbent, method, candidate_returns, deployed_returns, noise, at_episode,
  training_episodes, restarted, deployed_gains; with a key also ``mac``: the HMAC of
  ``certificate `` + the JSON text without it (sorted keys, no spaces) and the deployed
  gains. The tag grammar (``key=int``) cannot hold the certificate's real numbers; JSON
  in a standard String carries them exactly (floats round-trip) and any tool can read it.

ROS-free: the learner node, bringup and `pnac audit` share it.
"""

from __future__ import annotations

from collections.abc import Mapping
import hmac
import json
from typing import Any

from pnac_ros.wire.gains_auth import GainsKey
from pnac_ros.wire.tags import code_well_formed

__all__ = ['CERTIFICATE_KIND', 'DEPLOYMENT_KIND', 'certificate_text', 'read_certificate']

DEPLOYMENT_KIND = 'deployment'
CERTIFICATE_KIND = 'certificate'


def _body(fields: Mapping[str, Any]) -> str:
    return json.dumps({k: v for k, v in fields.items() if k != 'mac'}, sort_keys=True,
                      separators=(',', ':'), allow_nan=True)


def certificate_text(fields: Mapping[str, Any], key: GainsKey | None = None) -> str:
    """Return the JSON text of a certificate (``deployed_gains`` required), signed with `key`."""
    body = _body(fields)
    if key is None:
        return body
    mac = key.code(f'{CERTIFICATE_KIND} {body}', list(fields['deployed_gains']))
    return json.dumps(dict(json.loads(body), mac=mac), sort_keys=True, separators=(',', ':'))


def read_certificate(text: str, key: GainsKey | None = None) -> tuple[dict[str, Any], bool]:
    """
    Return (the certificate's fields, whether its code verifies with `key`).

    ValueError for text that is not a JSON object with ``deployed_gains``; without a key
    the second item is False.
    """
    try:
        fields = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f'a deployment certificate must be JSON: {exc}') from None
    if not isinstance(fields, dict) or not isinstance(fields.get('deployed_gains'), list):
        raise ValueError('a deployment certificate must be a JSON object with deployed_gains')
    if key is None or not code_well_formed(fields.get('mac')):
        return fields, False
    code = key.code(f'{CERTIFICATE_KIND} {_body(fields)}', fields['deployed_gains'])
    return fields, hmac.compare_digest(code, fields['mac'])
