"""
The graph's wire contract: message layouts and tags, QoS profiles, types by name.

``messages`` (layouts and tags), ``qos`` (profiles), ``type_names`` (types by name),
``diagnostics`` (status levels): nodes, bags, the live views and bringup all import it, so
none of them needs another's modules.
"""
