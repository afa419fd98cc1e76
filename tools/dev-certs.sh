#!/usr/bin/env bash
# Makes a development certificate authority and a certificate pair for the two hosts of a
# bridged session (docs/bridge.md): the robot host's (its listening side; the names and
# addresses the xr host connects to are its subject alternative names) and the xr host's.
# Both are signed by the same CA and both are used for mutual TLS: each host proves itself
# with its own and trusts only certificates from this CA. For development and tests only:
# the CA's key lies beside the certificates, unencrypted.
#
#   tools/dev-certs.sh OUT_DIR [ROBOT_ADDRESS_OR_NAME ...]     (default: 127.0.0.1 localhost)
#
# Writes OUT_DIR/{ca.pem,ca.key,robot.pem,robot.key,xr.pem,xr.key}. Needs openssl.
set -euo pipefail

if [[ $# -lt 1 || "$1" == -* ]]; then
    echo "usage: $0 OUT_DIR [ROBOT_ADDRESS_OR_NAME ...]" >&2
    exit 2
fi
out=$1
shift
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=(127.0.0.1 localhost)
command -v openssl >/dev/null || { echo "$0: openssl is needed (apt-get install openssl)" >&2; exit 1; }

mkdir -p "$out"
days=825
ext=$(mktemp)
trap 'rm -f "$ext" "$out"/*.csr "$out"/*.srl' EXIT

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; chmod 600 "$1"; }

# the certificate authority
key "$out/ca.key"
openssl req -x509 -new -key "$out/ca.key" -sha256 -days "$days" -subj "/CN=Tandem development CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -out "$out/ca.pem"

# one host's certificate: $1 name, $2 CN, $3 subjectAltName
host() {
    key "$out/$1.key"
    openssl req -new -key "$out/$1.key" -subj "/CN=$2" -out "$out/$1.csr"
    {
        echo "basicConstraints=critical,CA:FALSE"
        echo "keyUsage=critical,digitalSignature"
        echo "extendedKeyUsage=serverAuth,clientAuth"
        echo "subjectAltName=$3"
    } >"$ext"
    openssl x509 -req -in "$out/$1.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" -CAcreateserial -sha256 \
        -days "$days" -extfile "$ext" -out "$out/$1.pem" 2>/dev/null
}

san=""
for n in "${names[@]}"; do
    if [[ $n =~ ^[0-9.]+$ || $n == *:* ]]; then san+="IP:$n,"; else san+="DNS:$n,"; fi
done
host robot "tandem-robot" "${san%,}"
host xr "tandem-xr" "DNS:tandem-xr"

openssl verify -CAfile "$out/ca.pem" "$out/robot.pem" "$out/xr.pem" >/dev/null
echo "wrote $out/{ca,robot,xr}.{pem,key} (robot host names: ${names[*]})"
