// The DDS Security files checked as Cyclone's plugins will check them, with OpenSSL, before
// the participant (and before the drives): the identity certificate chains to the CA and is
// within its dates, the private key is the certificate's, governance and permissions are
// S/MIME signed by the permissions CA, and the permissions are valid now and name the
// certificate's subject. Each failure names the file and what is wrong with it.
#include "tau/dds/security_check.hpp"

#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/x509.h>
#include <openssl/x509_vfy.h>

#include <algorithm>
#include <cctype>
#include <ctime>
#include <map>
#include <memory>
#include <string>

namespace tau::dds {
namespace {

template <class T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const noexcept { Free(p); }
};
using Bio = std::unique_ptr<BIO, Deleter<BIO, BIO_free_all>>;
using Cert = std::unique_ptr<X509, Deleter<X509, X509_free>>;
using Key = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using Store = std::unique_ptr<X509_STORE, Deleter<X509_STORE, X509_STORE_free>>;
using StoreCtx = std::unique_ptr<X509_STORE_CTX, Deleter<X509_STORE_CTX, X509_STORE_CTX_free>>;
using Pkcs7 = std::unique_ptr<PKCS7, Deleter<PKCS7, PKCS7_free>>;

[[noreturn]] void fail(const std::string& file, const std::string& what) {
  ERR_clear_error();
  throw DdsError("security: " + file + ": " + what);
}

// OpenSSL's reason for the last error, or "" when it gave none.
std::string openssl_reason() {
  const unsigned long e = ERR_peek_last_error();
  const char* r = e != 0 ? ERR_reason_error_string(e) : nullptr;
  return r != nullptr ? r : "";
}

Bio open_file(const std::string& file) {
  Bio bio(BIO_new_file(file.c_str(), "r"));
  if (!bio) fail(file, "cannot be read");
  return bio;
}

Cert read_certificate(const std::string& file) {
  const Bio bio = open_file(file);
  Cert cert(PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr));
  if (!cert) fail(file, "is not a PEM certificate (" + openssl_reason() + ")");
  return cert;
}

std::string asn1_time(const ASN1_TIME* t) {
  const Bio bio(BIO_new(BIO_s_mem()));
  if (!bio || ASN1_TIME_print(bio.get(), t) != 1) return "?";
  char* data = nullptr;
  const long n = BIO_get_mem_data(bio.get(), &data);
  return std::string(data, static_cast<std::size_t>(std::max(0L, n)));
}

// The subject as "key=value" pairs (short names), for an order-insensitive comparison with
// the permissions' subject_name (RFC 2253 there, whichever order).
std::map<std::string, std::string> subject_of(const X509* cert) {
  std::map<std::string, std::string> out;
  const X509_NAME* name = X509_get_subject_name(cert);
  for (int i = 0; i < X509_NAME_entry_count(name); ++i) {
    const X509_NAME_ENTRY* e = X509_NAME_get_entry(name, i);
    const int nid = OBJ_obj2nid(X509_NAME_ENTRY_get_object(e));
    const ASN1_STRING* v = X509_NAME_ENTRY_get_data(e);
    const char* sn = OBJ_nid2sn(nid);
    out[sn != nullptr ? sn : "?"] =
        std::string(reinterpret_cast<const char*>(ASN1_STRING_get0_data(v)),
                    static_cast<std::size_t>(ASN1_STRING_length(v)));
  }
  return out;
}

std::string trim(std::string s) {
  const auto space = [](unsigned char c) { return std::isspace(c) != 0; };
  while (!s.empty() && space(static_cast<unsigned char>(s.front()))) s.erase(s.begin());
  while (!s.empty() && space(static_cast<unsigned char>(s.back()))) s.pop_back();
  return s;
}

// "CN=controller,O=TAU cell" or "/O=TAU cell/CN=controller" -> pairs.
std::map<std::string, std::string> parse_subject(const std::string& text) {
  std::map<std::string, std::string> out;
  const char sep = !text.empty() && text.front() == '/' ? '/' : ',';
  std::size_t i = 0;
  while (i <= text.size()) {
    std::size_t j = text.find(sep, i);
    if (j == std::string::npos) j = text.size();
    const std::string part = text.substr(i, j - i);
    const std::size_t eq = part.find('=');
    if (eq != std::string::npos) out[trim(part.substr(0, eq))] = trim(part.substr(eq + 1));
    i = j + 1;
  }
  return out;
}

std::string between(const std::string& text, const std::string& tag) {
  const std::string open = "<" + tag + ">";
  const std::string close = "</" + tag + ">";
  const std::size_t a = text.find(open);
  if (a == std::string::npos) return {};
  const std::size_t b = text.find(close, a + open.size());
  if (b == std::string::npos) return {};
  return trim(text.substr(a + open.size(), b - a - open.size()));
}

// "2026-12-23T16:00:00" (the permissions' validity, UTC) -> time_t; -1 when unreadable.
std::time_t xml_time(const std::string& text) {
  std::tm tm{};
  if (std::sscanf(text.c_str(), "%d-%d-%dT%d:%d:%d", &tm.tm_year, &tm.tm_mon, &tm.tm_mday,
                  &tm.tm_hour, &tm.tm_min, &tm.tm_sec) != 6) {
    return -1;
  }
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  return timegm(&tm);
}

// Verifies the S/MIME signature of `file` against `ca` (the file named `ca_file`); returns the
// signed content (the document).
std::string verified_document(const std::string& file, X509* ca, const std::string& ca_file) {
  const Bio in = open_file(file);
  BIO* content_raw = nullptr;
  const Pkcs7 p7(SMIME_read_PKCS7(in.get(), &content_raw));
  const Bio content(content_raw);
  if (!p7) fail(file, "is not an S/MIME signed document (" + openssl_reason() + ")");
  const Store store(X509_STORE_new());
  if (!store || X509_STORE_add_cert(store.get(), ca) != 1) fail(ca_file, "cannot be used as CA");
  const Bio out(BIO_new(BIO_s_mem()));
  if (PKCS7_verify(p7.get(), nullptr, store.get(), content.get(), out.get(), PKCS7_TEXT) != 1) {
    const std::string why = openssl_reason();
    fail(file, "its signature does not verify against " + ca_file + " (" + why +
                   "): signed by another CA, or changed after it was signed; make it again "
                   "with tools/dds-certs");
  }
  char* data = nullptr;
  const long n = BIO_get_mem_data(out.get(), &data);
  return std::string(data, static_cast<std::size_t>(std::max(0L, n)));
}

}  // namespace

void verify_security_files(const SecurityFiles& f, std::int64_t now_s) {
  ERR_clear_error();
  const Cert ca = read_certificate(f.identity_ca);
  const Cert cert = read_certificate(f.identity_certificate);
  const std::time_t now = static_cast<std::time_t>(now_s);
  // The CA's own dates, then the identity's chain to it with its dates.
  if (X509_cmp_time(X509_get0_notAfter(ca.get()), const_cast<std::time_t*>(&now)) < 0) {
    fail(f.identity_ca, "the CA certificate expired on " + asn1_time(X509_get0_notAfter(ca.get())));
  }
  {
    const Store store(X509_STORE_new());
    const StoreCtx ctx(X509_STORE_CTX_new());
    if (!store || !ctx || X509_STORE_add_cert(store.get(), ca.get()) != 1 ||
        X509_STORE_CTX_init(ctx.get(), store.get(), cert.get(), nullptr) != 1) {
      fail(f.identity_ca, "cannot be used as CA (" + openssl_reason() + ")");
    }
    X509_STORE_CTX_set_time(ctx.get(), 0, now);
    if (X509_verify_cert(ctx.get()) != 1) {
      const int err = X509_STORE_CTX_get_error(ctx.get());
      std::string what = X509_verify_cert_error_string(err);
      if (err == X509_V_ERR_CERT_HAS_EXPIRED) {
        what = "expired on " + asn1_time(X509_get0_notAfter(cert.get()));
      } else if (err == X509_V_ERR_CERT_NOT_YET_VALID) {
        what = "not valid before " + asn1_time(X509_get0_notBefore(cert.get()));
      } else if (err == X509_V_ERR_UNABLE_TO_GET_ISSUER_CERT_LOCALLY ||
                 err == X509_V_ERR_UNABLE_TO_GET_ISSUER_CERT ||
                 err == X509_V_ERR_CERT_SIGNATURE_FAILURE ||
                 err == X509_V_ERR_UNABLE_TO_VERIFY_LEAF_SIGNATURE) {
        what = "not issued by the CA " + f.identity_ca + " (" + what +
               "): a certificate of another cell's CA?";
      }
      fail(f.identity_certificate, what);
    }
  }
  // The private key is the certificate's.
  {
    const Bio bio = open_file(f.private_key);
    const Key key(PEM_read_bio_PrivateKey(bio.get(), nullptr, nullptr, nullptr));
    if (!key) fail(f.private_key, "is not a PEM private key (" + openssl_reason() + ")");
    if (X509_check_private_key(cert.get(), key.get()) != 1) {
      fail(f.private_key, "is not the key of " + f.identity_certificate);
    }
  }
  const Cert permissions_ca =
      f.permissions_ca == f.identity_ca ? Cert(X509_dup(ca.get())) : read_certificate(f.permissions_ca);
  (void)verified_document(f.governance, permissions_ca.get(), f.permissions_ca);
  const std::string permissions =
      verified_document(f.permissions, permissions_ca.get(), f.permissions_ca);
  // The permissions name this identity and are valid now.
  const std::string subject = between(permissions, "subject_name");
  if (subject.empty()) fail(f.permissions, "names no subject_name");
  if (parse_subject(subject) != subject_of(cert.get())) {
    char* text = X509_NAME_oneline(X509_get_subject_name(cert.get()), nullptr, 0);
    const std::string cert_subject = text != nullptr ? text : "?";
    OPENSSL_free(text);
    fail(f.permissions, "grants '" + subject + "', not the subject of " +
                            f.identity_certificate + " (" + cert_subject +
                            "): the permissions of another identity?");
  }
  const std::string not_before = between(permissions, "not_before");
  const std::string not_after = between(permissions, "not_after");
  const std::time_t from = xml_time(not_before);
  const std::time_t until = xml_time(not_after);
  if (from < 0 || until < 0) fail(f.permissions, "has no readable validity (not_before/not_after)");
  if (now < from) fail(f.permissions, "not valid before " + not_before + " UTC");
  if (now > until) fail(f.permissions, "expired on " + not_after + " UTC");
}

}  // namespace tau::dds
