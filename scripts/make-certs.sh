#!/usr/bin/env bash
# A test certificate authority and one certificate per participant, for a fleet whose
# processes authenticate each other with mutual TLS (docs/network.md, "Access control").
#
#   scripts/make-certs.sh DIR NAME [NAME ...]
#
# writes DIR/ca.pem (the authority), and for every NAME DIR/NAME.pem (certificate, subject
# CN=NAME, valid for serving and connecting) and DIR/NAME.key (its private key, mode 600).
# The certificates hold the addresses the processes listen on as subject alternative names
# (default "IP:127.0.0.1,DNS:localhost"; set SHOAL_CERT_SAN for a real network, e.g.
# SHOAL_CERT_SAN="IP:10.0.0.3,DNS:auv3.local"). Needs openssl. For tests and trials: a real
# fleet's keys come from its operator's own authority.
set -euo pipefail
if [ $# -lt 2 ]; then
    echo "usage: $0 DIR NAME [NAME ...]" >&2
    exit 2
fi
dir=$1
shift
san=${SHOAL_CERT_SAN:-IP:127.0.0.1,DNS:localhost}
days=${SHOAL_CERT_DAYS:-30}
mkdir -p "$dir"
umask 077
ossl() { openssl "$@" 2> "$dir/.openssl.log" || { cat "$dir/.openssl.log" >&2; exit 1; }; }
if [ ! -f "$dir/ca.pem" ]; then
    ossl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$dir/ca.key"
    ossl req -x509 -new -key "$dir/ca.key" -sha256 -days "$days" -subj "/CN=shoal test CA" \
        -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
        -out "$dir/ca.pem"
fi
for name in "$@"; do
    case $name in
        *[!A-Za-z0-9_.-]*) echo "$0: $name: a name is letters, digits, '_', '.' and '-'" >&2; exit 2 ;;
    esac
    ossl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$dir/$name.key"
    ossl req -new -key "$dir/$name.key" -subj "/CN=$name" -out "$dir/$name.csr"
    printf '%s\n' "basicConstraints=critical,CA:FALSE" \
        "keyUsage=critical,digitalSignature" \
        "extendedKeyUsage=serverAuth,clientAuth" \
        "subjectAltName=$san" > "$dir/$name.ext"
    ossl x509 -req -in "$dir/$name.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca.key" \
        -CAcreateserial -days "$days" -sha256 -extfile "$dir/$name.ext" -out "$dir/$name.pem"
    rm -f "$dir/$name.csr" "$dir/$name.ext"
done
rm -f "$dir/.openssl.log" "$dir/ca.srl"
chmod 644 "$dir"/*.pem
