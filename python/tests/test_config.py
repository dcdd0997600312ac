"""core3d's network defaults survive a --zenoh-config file that does not set them."""

import json
import os
import tempfile
import unittest

from core3d_operator.node import zenoh_config


def value(config, key):
    return json.loads(config.get_json(key))


class ZenohConfigTest(unittest.TestCase):
    def config_from(self, text, listen=()):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "zenoh.json5")
            with open(path, "w") as out:
                out.write(text)
            return zenoh_config(list(listen), [], path)

    def test_a_file_with_only_other_keys_keeps_the_safe_defaults(self):
        config = self.config_from("{ metadata: { name: 'acl-only' } }")
        # Zenoh's own default would listen on tcp/[::]:0 with multicast scouting on.
        self.assertEqual(value(config, "listen/endpoints"), [])
        self.assertIs(value(config, "scouting/multicast/enabled"), False)
        self.assertIs(value(config, "scouting/gossip/enabled"), False)
        self.assertEqual(value(config, "mode"), "peer")

    def test_keys_the_file_sets_are_kept_and_listen_flags_win(self):
        config = self.config_from(
            "{ scouting: { multicast: { enabled: true } }, listen: { endpoints: ['tcp/127.0.0.1:7001'] } }"
        )
        self.assertIs(value(config, "scouting/multicast/enabled"), True)
        self.assertEqual(value(config, "listen/endpoints"), ["tcp/127.0.0.1:7001"])
        config = self.config_from("{}", listen=["tcp/127.0.0.1:7002"])
        self.assertEqual(value(config, "listen/endpoints"), ["tcp/127.0.0.1:7002"])

    def test_no_file_gets_the_defaults(self):
        config = zenoh_config([], [], None)
        self.assertEqual(value(config, "listen/endpoints"), [])
        self.assertIs(value(config, "scouting/multicast/enabled"), False)



class PeerTimeoutTest(unittest.TestCase):
    def test_finite_seconds_in_range_are_read(self):
        from core3d_operator.node import peer_timeout_seconds

        self.assertEqual(peer_timeout_seconds("2.5"), 2.5)
        self.assertEqual(peer_timeout_seconds("604800"), 604800.0)

    def test_infinite_huge_negative_and_nan_are_usage_errors(self):
        import argparse

        from core3d_operator.node import peer_timeout_seconds

        for bad in ["inf", "1e20", "-1", "nan", "abc"]:
            with self.assertRaises(argparse.ArgumentTypeError, msg=bad):
                peer_timeout_seconds(bad)


if __name__ == "__main__":
    unittest.main()
